//! Micro-benchmarks of the neighbour search and the two passes (criterion).
//! `cargo bench --bench passes`; the drop at R/Δx = 50 (7 860 particles) after 5 steps.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use deltasph::Vector;
use deltasph::cases::registry::load_case;
use deltasph::io::config::parse_override;
use deltasph::neighbors::{CellGrid, NeighborList};
use deltasph::run::drop_simulation;
use deltasph::scheme::{Diffusion, StageOut, Workspace};

fn passes(c: &mut Criterion) {
    let set: Vec<_> = ["resolution=50"]
        .iter()
        .map(|s| parse_override(s).unwrap())
        .collect();
    let cfg = load_case("oscillating_drop", &set).unwrap();
    let mut sim = drop_simulation(&cfg).unwrap();
    for _ in 0..5 {
        sim.step(None).unwrap();
    }
    let phys = sim.phys.clone();
    let (support, skin) = (phys.kernel.support(), cfg.numerics.skin_over_h * phys.h());
    let grid = CellGrid::new(&sim.particles.pos, support + skin).unwrap();
    sim.particles.permute(grid.order());
    let p = sim.particles.clone();
    let n = p.len();
    let mut list = NeighborList::build(&p.pos, support, skin).unwrap();
    let st = p.state();
    let mut grad = vec![Vector::ZERO; n];
    let mut ws = Workspace::default();
    let pairs = phys.renormalized_gradient_in(&mut ws, &list, st, &mut grad);
    let mut out = vec![StageOut::default(); n];

    let mut g = c.benchmark_group("drop_r50");
    g.throughput(Throughput::Elements(n as u64));
    g.bench_function("neighbour_search", |b| {
        b.iter(|| list.rebuild(&p.pos, support, skin).unwrap())
    });
    g.throughput(Throughput::Elements(pairs));
    g.bench_function("gradient_pass", |b| {
        b.iter(|| phys.renormalized_gradient_in(&mut ws, &list, st, &mut grad))
    });
    g.bench_function("stage_pass", |b| {
        b.iter(|| phys.stage_in(&mut ws, &list, st, Diffusion::Compute(&grad), &mut out))
    });
    g.finish();
}

criterion_group!(benches, passes);
criterion_main!(benches);
