//! The cost of the wall images on the dam break (docs/performance.md): the state after
//! a short run, then the stage pass timed with and without its walls, and the pairs each adds.
//!
//! `cargo run --release --example wall_cost -- [a/Δx = 100] [steps = 300] [threads = 1]`

use deltasph::cases::registry::{CaseConfig, load};
use deltasph::io::config::parse_override;
use deltasph::neighbors::NeighborList;
use deltasph::run::gravity_simulation;
use deltasph::scheme::{Diffusion, State, Workspace};
use deltasph::walls::Walls;
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let res: u32 = args.get(1).map_or(100, |s| s.parse().expect("a/Δx"));
    let steps: u64 = args.get(2).map_or(300, |s| s.parse().expect("steps"));
    let threads: usize = args.get(3).map_or(1, |s| s.parse().expect("threads"));
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .unwrap();
    let set = [format!("resolution={res}")];
    let o: Vec<_> = set.iter().map(|s| parse_override(s).unwrap()).collect();
    let CaseConfig::DamBreak(cfg) = load("dam_break", &o).unwrap() else {
        unreachable!()
    };
    let mut sim = gravity_simulation(&cfg).unwrap();
    let t0 = Instant::now();
    for _ in 0..steps {
        sim.step(None).unwrap();
    }
    let run_s = t0.elapsed().as_secs_f64();
    let p = &sim.particles;
    let n = p.len();
    let phys = sim.phys.clone();
    let mut bare = phys.clone();
    bare.boundaries.walls = Walls::default();
    let st = State {
        pos: &p.pos,
        vel: &p.vel,
        rho: &p.rho,
        mass: &p.mass,
    };
    let nl = NeighborList::build(&p.pos, phys.kernel.support(), 0.3 * phys.h()).unwrap();
    let frozen = vec![0.0; n];
    let mut out = vec![Default::default(); n];
    let mut time = |ph: &deltasph::scheme::Physics<2>| {
        let mut ws = Workspace::default();
        let mut pairs = 0;
        let mut best = f64::INFINITY;
        for _ in 0..30 {
            let t = Instant::now();
            pairs = ph.stage_in(&mut ws, &nl, st, Diffusion::Frozen(&frozen), &mut out);
            best = best.min(t.elapsed().as_secs_f64());
        }
        (best, pairs, ws.tail().len(), ws.tail().pairs())
    };
    let (tw, pw, images, tail_pairs) = time(&phys);
    let (tb, pb, _, _) = time(&bare);
    println!(
        "dam break a/Δx = {res}, {n} particles, t√(2g/a) = {:.2} after {steps} steps ({:.3e} particle-steps/s over them, {threads} threads)",
        sim.t * (2.0f64).sqrt(),
        (n as f64 * steps as f64) / run_s
    );
    println!(
        "stage pass (frozen 𝒟): {:.3} ms with walls, {:.3} ms without (+{:.1}%); {images} images ({:.1}% of N), pairs {pw} vs {pb} (+{tail_pairs} tail pairs, {:.1}%)",
        tw * 1e3,
        tb * 1e3,
        100.0 * (tw / tb - 1.0),
        100.0 * images as f64 / n as f64,
        100.0 * tail_pairs as f64 / pb as f64
    );
}
