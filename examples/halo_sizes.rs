//! Halo sizes of the two decompositions (docs/performance.md "Distributed runs"): a
//! disc (2D) and a ball (3D) of particles on a unit lattice, cut into P = 2..64 virtual ranks by
//! slabs and by the Hilbert curve, with the shallow halo and the list cell of the drop
//! (2h + skin = 4.6 Δx). Prints, per P, the owned and halo particles per rank (mean, max) and
//! the total halo over the owned count. Deterministic (no timing):
//!   cargo run --release --example halo_sizes [R2D] [R3D] [MAX_RANKS]   (default 200, 30, 64)
use deltasph::comm::VirtualWorld;
use deltasph::dist::{Decomposition, Domain, Partition};
use deltasph::math::Vector;
use deltasph::particles::Particles;
use std::sync::Arc;

fn lattice<const D: usize>(r: i64) -> Particles<D> {
    let mut p = Particles::<D>::default();
    let side = 2 * r + 1;
    for k in 0..side.pow(D as u32) {
        let mut x = Vector::<D>::ZERO;
        let mut rest = k;
        for a in 0..D {
            x[a] = (rest % side - r) as f64 + 0.5;
            rest /= side;
        }
        if x.norm() < r as f64 {
            p.push(x, Vector::ZERO, 1.0, 1.0);
        }
    }
    p
}

fn study<const D: usize>(r: i64, max_ranks: usize) {
    let all = lattice::<D>(r);
    println!(
        "{D}D, R/Δx = {r}: {} particles; cell 4.6 Δx, shallow halo (3 cells)",
        all.len()
    );
    println!("ranks  decomposition  owned/rank  halo/rank (mean, max)  halo total / N");
    for p in [2usize, 4, 8, 16, 32, 64]
        .into_iter()
        .filter(|&p| p <= max_ranks)
    {
        for how in [
            Decomposition::Slabs,
            Decomposition::Curve,
            Decomposition::Auto,
        ] {
            let all = &all;
            let got: Vec<(usize, usize, Decomposition)> = std::thread::scope(|s| {
                let hs: Vec<_> = VirtualWorld::ranks(p)
                    .into_iter()
                    .map(|c| {
                        s.spawn(move || {
                            let (mut d, mut mine) =
                                Domain::new(Arc::new(c), Partition::Balanced, all.clone());
                            d.set_decomposition(how);
                            d.resort(&mut mine, 4.6, None).unwrap();
                            (d.owned, d.halo(), d.decomposition().1)
                        })
                    })
                    .collect();
                hs.into_iter().map(|h| h.join().unwrap()).collect()
            });
            let halo: usize = got.iter().map(|g| g.1).sum();
            let max = got.iter().map(|g| g.1).max().unwrap();
            let name = if how == Decomposition::Auto {
                format!("auto → {}", got[0].2.name())
            } else {
                how.name().to_string()
            };
            println!(
                "{p:5}  {name:13}  {:10.0}  {:9.0}, {max:9}      {:.3}",
                all.len() as f64 / p as f64,
                halo as f64 / p as f64,
                halo as f64 / all.len() as f64
            );
        }
    }
}

fn main() {
    let args: Vec<i64> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let max_ranks = args.get(2).copied().unwrap_or(64) as usize;
    study::<2>(args.first().copied().unwrap_or(200), max_ranks);
    study::<3>(args.get(1).copied().unwrap_or(30), max_ranks);
}
