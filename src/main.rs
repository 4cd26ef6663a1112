use clap::Parser;

fn main() {
    let cli = deltasph::cli::Cli::parse();
    if let Err(e) = deltasph::cli::main_with(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
