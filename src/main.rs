use clap::Parser;

fn main() {
    let cli = deltasph::cli::Cli::parse();
    if let Err(e) = deltasph::cli::main_with(cli) {
        eprintln!("error: {e:#}");
        // an interrupted run exits with 128 + the signal (130 SIGINT, 143 SIGTERM, 129 SIGHUP)
        let sig = deltasph::run::INTERRUPT_SIGNAL.load(std::sync::atomic::Ordering::SeqCst);
        std::process::exit(if sig != 0 { 128 + sig as i32 } else { 1 });
    }
}
