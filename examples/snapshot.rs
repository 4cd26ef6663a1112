//! A picture of one particle snapshot (docs/gallery.md): the particles of a run's last
//! snapshot (or of a given `.vtu`) as dots coloured by the pressure, the speed or the density,
//! with a colour bar, equal axis scales and the case, field and time in the title:
//!   cargo run --release --example snapshot -- DIR [--field pressure|speed|density] [--out PNG]
//! DIR is a run directory written with `--set snapshot_every=…` (its particles.pvd's last
//! snapshot), a `.pvd`, or one `particles/NNNNNN.vtu`; the default picture is
//! snapshot_FIELD.png in the current directory.
use anyhow::Context;
use deltasph::gallery::{Field, draw_snapshot, last_snapshot, read_vtu, title_for};
use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args().skip(1);
    let (mut input, mut field, mut out) = (None, Field::Pressure, None);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--field" => field = Field::parse(&args.next().context("--field needs a value")?)?,
            "--out" => out = Some(PathBuf::from(args.next().context("--out needs a value")?)),
            "-h" | "--help" => {
                println!(
                    "usage: snapshot DIR|FILE.pvd|FILE.vtu [--field pressure|speed|density] \
                     [--out PNG]"
                );
                return Ok(());
            }
            _ if input.is_none() => input = Some(PathBuf::from(a)),
            _ => anyhow::bail!("unexpected argument `{a}` (see --help)"),
        }
    }
    let input = input.context("usage: snapshot DIR|FILE.pvd|FILE.vtu [--field …] [--out PNG]")?;
    let file = last_snapshot(&input)?;
    let snap = read_vtu(&file)?;
    // the run directory: the input itself, or the directory above particles/
    let run_dir = if input.is_dir() {
        Some(input.clone())
    } else {
        file.parent()
            .and_then(|p| {
                if p.ends_with("particles") {
                    p.parent()
                } else {
                    Some(p)
                }
            })
            .map(PathBuf::from)
    };
    let name = match field {
        Field::Pressure => "pressure",
        Field::Speed => "speed",
        Field::Density => "density",
    };
    // (not inside the run directory: its files are the run's, listed in its manifest)
    let out = out.unwrap_or_else(|| PathBuf::from(format!("snapshot_{name}.png")));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let title = title_for(run_dir.as_deref(), &snap, field);
    draw_snapshot(&out, &snap, field, &title)?;
    println!(
        "wrote {} ({} particles, {})",
        out.display(),
        snap.points.len(),
        file.display()
    );
    Ok(())
}
