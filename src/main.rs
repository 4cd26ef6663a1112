use clap::Parser;
/// deltasph's message for an allocation that fails (src/alloc.rs).
#[global_allocator]
static ALLOCATOR: deltasph::alloc::Allocator = deltasph::alloc::Allocator;

fn main() {
    let cli = deltasph::cli::Cli::parse();
    if let Err(e) = deltasph::cli::main_with(cli) {
        // `… | head`: the reader has what it wanted
        if e.downcast_ref::<deltasph::io::StdoutClosed>().is_some() {
            std::process::exit(0);
        }
        deltasph::io::eprint_line(&format!("error: {e:#}"));
        // an interrupted run exits with 128 + the signal (130 SIGINT, 143 SIGTERM, 129 SIGHUP)
        // a completed run with a suspect result exits with 3
        let sig = deltasph::run::INTERRUPT_SIGNAL.load(std::sync::atomic::Ordering::SeqCst);
        let code = if sig != 0 {
            128 + sig as i32
        } else if e.downcast_ref::<deltasph::run::SuspectRun>().is_some() {
            3
        } else {
            1
        };
        std::process::exit(code);
    }
}
