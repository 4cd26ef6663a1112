//! Which instruction set the vectorized code runs: a leaf module that the neighbour search and
//! the passes both use (neither imports the other for it).

use std::sync::OnceLock;

/// Which implementation of the neighbour blocks runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Level {
    /// Plain Rust lane arrays (auto-vectorized for the target's baseline).
    Baseline,
    /// x86-64 AVX2 intrinsics (both passes, both forms, 2D and 3D, fluid and tail neighbours;
    /// and the neighbour-list count).
    Avx2,
}

impl Level {
    /// The best level this CPU supports; `DELTASPH_SIMD=baseline` forces the lane arrays (for
    /// benchmarks and tests).
    pub fn detect() -> Level {
        static LEVEL: OnceLock<Level> = OnceLock::new();
        *LEVEL.get_or_init(|| {
            let best = Self::available()
                .into_iter()
                .last()
                .unwrap_or(Level::Baseline);
            match std::env::var("DELTASPH_SIMD").ok().as_deref() {
                Some("baseline") => Level::Baseline,
                _ => best,
            }
        })
    }

    /// Every level this CPU can run, baseline first.
    pub fn available() -> Vec<Level> {
        let mut v = vec![Level::Baseline];
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2")
            && std::arch::is_x86_feature_detected!("popcnt")
        {
            v.push(Level::Avx2);
        }
        v
    }

    /// The level's name (`baseline`, `avx2`; `DELTASPH_SIMD=baseline` selects the first), as the
    /// benchmark reports write it.
    pub fn name(self) -> &'static str {
        match self {
            Level::Baseline => "baseline",
            Level::Avx2 => "avx2",
        }
    }
}
