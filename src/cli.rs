//! Command-line interface: raw arguments become a validated configuration here, once.

use crate::io::config::{BUILTIN_CASES, load, parse_override};
use crate::plot::plot_run;
use crate::reproduce::{ReproduceOptions, reproduce_drop};
use crate::run::{RunOptions, VERSION, run_case};
use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "deltasph", version = VERSION, about = "δ-SPH solver with an exact energy budget")]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Run a case (a built-in name or a TOML case file) and write energy.csv, probes.csv and
    /// summary.json into the output directory.
    Run {
        /// Built-in case name (see `deltasph cases`) or path to a TOML case file.
        #[arg(default_value = "oscillating_drop")]
        case: String,
        /// Output directory (default: results/<case>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Override a configuration key, e.g. --set resolution=40 (repeatable).
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Worker threads (0 = all cores); same as --set threads=N.
        #[arg(long)]
        threads: Option<usize>,
        /// Print the fully resolved configuration as TOML and exit.
        #[arg(long)]
        print_config: bool,
        /// No progress output.
        #[arg(long, short)]
        quiet: bool,
    },
    /// List the built-in cases.
    Cases,
    /// Reproduce the paper's studies: `drop` (Sec. V, figures 1–10 and RK4 vs symplectic).
    Reproduce {
        /// Which study: `drop`.
        study: String,
        /// Resolutions / 4 and durations / 3: minutes instead of hours.
        #[arg(long)]
        quick: bool,
        /// Output directory (default: results/reproduce_<study>[_quick]).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Only this figure's study (1–11).
        #[arg(long)]
        figure: Option<u32>,
        /// Worker threads (0 = all cores).
        #[arg(long, default_value_t = 0)]
        threads: usize,
    },
    /// Draw the figures of a run directory (energy budget, probes) into DIR/figures.
    Plot {
        /// A directory written by `deltasph run`.
        dir: PathBuf,
    },
}

/// Run the CLI; returns the process exit code.
pub fn main_with(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Cases => {
            for (name, desc) in BUILTIN_CASES {
                println!("{name:<20} {desc}");
            }
            Ok(())
        }
        Command::Run {
            case,
            out,
            set,
            threads,
            print_config,
            quiet,
        } => {
            let mut overrides = set
                .iter()
                .map(|s| parse_override(s))
                .collect::<Result<Vec<_>, _>>()?;
            if let Some(t) = threads {
                overrides.push(("threads".into(), toml::Value::Integer(t as i64)));
            }
            let cfg = load(&case, &overrides)?;
            if print_config {
                print!("{}", cfg.to_toml());
                return Ok(());
            }
            let out = out.unwrap_or_else(|| PathBuf::from("results").join(cfg.name()));
            let opts = RunOptions {
                out: out.clone(),
                quiet,
                particles_csv: false,
            };
            let result = run_case(&cfg, &opts);
            // figures of whatever was computed, also for a diverged run
            match plot_run(&out) {
                Ok(files) if !quiet => {
                    for f in files {
                        eprintln!("wrote {}", f.display());
                    }
                }
                Ok(_) => {}
                Err(e) => eprintln!("warning: no figures: {e:#}"),
            }
            result.map(|_| ())
        }
        Command::Reproduce {
            study,
            quick,
            out,
            figure,
            threads,
        } => {
            if study != "drop" {
                anyhow::bail!("unknown study `{study}` (allowed: drop)");
            }
            let out = out.unwrap_or_else(|| {
                PathBuf::from("results").join(format!(
                    "reproduce_{study}{}",
                    if quick { "_quick" } else { "" }
                ))
            });
            let opts = ReproduceOptions {
                out,
                quick,
                figure,
                threads,
            };
            for f in reproduce_drop(&opts)? {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
        Command::Plot { dir } => {
            for f in plot_run(&dir)? {
                println!("wrote {}", f.display());
            }
            Ok(())
        }
    }
}
