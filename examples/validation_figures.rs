//! Redraws the validation figures committed in docs/validation/ from the CSVs beside them (the
//! runs behind them are not kept; the CSVs are read, never written), at the resolutions of
//! docs/validation.md's table:
//!
//! ```sh
//! cargo run --release --example validation_figures [-- DIR]   # DIR: docs/validation
//! ```

use std::path::PathBuf;

fn main() -> anyhow::Result<()> {
    let dir = PathBuf::from(
        std::env::args()
            .nth(1)
            .unwrap_or_else(|| "docs/validation".into()),
    );
    let res = [
        ("hydrostatic_tank", 40.0),
        ("dam_break", 80.0),
        ("dam_break_wall", 80.0),
        ("dam_break_3d", 30.0),
    ];
    for f in deltasph::validate::redraw(&dir, &res)? {
        println!("wrote {}", f.display());
    }
    Ok(())
}
