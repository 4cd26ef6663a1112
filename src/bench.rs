//! `deltasph bench`: phase timings of the δ-SPH oscillating drop (RK4, frozen diffusion).
//!
//! After a warm-up of a few steps, each phase is timed on the same state, repeated K times:
//! the neighbour search (cell sort + CSR list with skin), the frozen-diffusion pass (the
//! renormalized gradient), the stage pass (continuity + momentum + powers, with 𝒟 computed),
//! and whole time steps. Reported: wall time per call, particle-steps (or particle-passes) per
//! second, pair interactions per second and ns per pair per core.

use crate::cases::registry::{CaseConfig, DropConfig, load, load_case};
use crate::io::config::parse_override;
use crate::math::Vector;
use crate::neighbors::{CellGrid, NeighborList};
use crate::run::{drop_simulation, drop3d_simulation};
use crate::scheme::{Diffusion, StageOut, Workspace};
use crate::sim::Simulation;
use serde::Serialize;
use std::time::Instant;

#[derive(Serialize, Debug, Clone)]
pub struct Phase {
    pub name: String,
    pub seconds_per_call: f64,
    pub particles_per_s: f64,
    pub pairs_per_s: f64,
    pub ns_per_pair_per_core: f64,
}

#[derive(Serialize, Debug, Clone)]
pub struct BenchReport {
    /// 2 (the paper's drop) or 3 (the 3D drop).
    pub dimension: usize,
    pub resolution: u32,
    pub particles: usize,
    pub threads: usize,
    pub steps: usize,
    pub pairs_per_pass: u64,
    pub phases: Vec<Phase>,
    pub heap_bytes_per_particle: f64,
    /// The instruction set of the passes ([`crate::simd::Level`]).
    pub simd: String,
    /// How the neighbour list is stored ([`crate::neighbors::ListFormat`]).
    pub list: String,
    pub version: String,
}

/// Median seconds per call of `reps` calls (after one warm-up call): robust to the other jobs
/// of a shared machine, which only ever make calls slower.
fn time<F: FnMut()>(reps: usize, mut f: F) -> f64 {
    f(); // warm caches
    let mut s: Vec<f64> = (0..reps)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .collect();
    s.sort_by(f64::total_cmp);
    s[s.len() / 2]
}

/// Time the phases of the drop at R/Δx = `resolution` in `dimension` 2 or 3.
pub fn bench(
    resolution: u32,
    steps: usize,
    threads: usize,
    dimension: usize,
) -> anyhow::Result<BenchReport> {
    let threads = if threads == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        threads
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    pool.install(|| {
        let set: Vec<_> = [format!("resolution={resolution}"), "scheme=delta".into()]
            .iter()
            .map(|s| parse_override(s))
            .collect::<Result<_, _>>()?;
        let case = match dimension {
            2 => "oscillating_drop",
            3 => "oscillating_drop_3d",
            d => anyhow::bail!("--dimension {d}: allowed 2 or 3"),
        };
        crate::run::check_fits(&load(case, &set)?, threads)?;
        match dimension {
            2 => {
                let cfg = load_case("oscillating_drop", &set)?;
                let sim = drop_simulation(&cfg).map_err(|e| anyhow::anyhow!("{e}"))?;
                phases(sim, cfg.numerics.skin_over_h, resolution, steps, threads)
            }
            3 => {
                let CaseConfig::Drop3d(cfg) = load("oscillating_drop_3d", &set)? else {
                    unreachable!("the 3D drop's configuration")
                };
                let sim = drop3d_simulation(&cfg).map_err(|e| anyhow::anyhow!("{e}"))?;
                phases(sim, cfg.numerics.skin_over_h, resolution, steps, threads)
            }
            d => anyhow::bail!("--dimension {d}: allowed 2 or 3"),
        }
    })
}

fn phases<const D: usize>(
    mut sim: Simulation<D>,
    skin_over_h: f64,
    resolution: u32,
    steps: usize,
    threads: usize,
) -> anyhow::Result<BenchReport> {
    {
        for _ in 0..5 {
            sim.step(None).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let phys = sim.phys.clone();
        let n = sim.particles.len();
        let support = phys.kernel.support();
        let skin = skin_over_h * phys.h();
        // sort once so the passes see the layout the run uses
        let grid = CellGrid::new(&sim.particles.pos, support + skin)?;
        sim.particles.permute(grid.order());
        let p = sim.particles.clone();
        let mut list = NeighborList::build(&p.pos, support, skin)?;
        let st = p.state();
        let mut grad = vec![Vector::ZERO; n];
        let mut ws = Workspace::default();
        let pairs = phys.renormalized_gradient_in(&mut ws, &list, st, &mut grad);
        let mut out = vec![StageOut::default(); n];
        let reps = steps.max(1);
        let t_nb = time(reps, || {
            let g = CellGrid::new(&p.pos, support + skin).expect("grid");
            std::hint::black_box(g.order());
            list.rebuild(&p.pos, support, skin).expect("list");
        });
        let t_grad = time(reps, || {
            phys.renormalized_gradient_in(&mut ws, &list, st, &mut grad);
        });
        let t_stage = time(reps, || {
            phys.stage_in(&mut ws, &list, st, Diffusion::Compute(&grad), &mut out);
        });
        // whole steps: the mean, which includes the occasional list rebuilds a run pays for
        let before = sim.stats;
        let t0 = Instant::now();
        for _ in 0..reps {
            sim.step(None).map_err(|e| anyhow::anyhow!("{e}"))?;
        }
        let t_step = t0.elapsed().as_secs_f64() / reps as f64;
        let step_pairs = (sim.stats.pair_interactions - before.pair_interactions) / reps as u64;
        let phase = |name: &str, s: f64, pairs: u64| Phase {
            name: name.into(),
            seconds_per_call: s,
            particles_per_s: n as f64 / s,
            pairs_per_s: pairs as f64 / s,
            ns_per_pair_per_core: if pairs > 0 {
                s * 1e9 * threads as f64 / pairs as f64
            } else {
                f64::NAN
            },
        };
        Ok(BenchReport {
            dimension: D,
            resolution,
            particles: n,
            threads,
            steps: reps,
            pairs_per_pass: pairs,
            phases: vec![
                phase("neighbour search (sort + list)", t_nb, list.pairs() as u64),
                phase(
                    "frozen-diffusion pass (renormalized gradient)",
                    t_grad,
                    pairs,
                ),
                phase(
                    "stage pass (continuity + momentum + powers)",
                    t_stage,
                    pairs,
                ),
                phase("whole RK4 step", t_step, step_pairs),
            ],
            heap_bytes_per_particle: sim.heap_bytes() as f64 / n as f64,
            simd: ws.level().name().into(),
            list: list.format().name().into(),
            version: crate::run::VERSION.into(),
        })
    }
}

impl BenchReport {
    pub fn table(&self) -> String {
        let mut s = format!(
            "deltasph bench {}: δ-SPH drop ({}D), R/Δx = {}, {} particles, {} threads, SIMD {}, \
             list {}, {} repetitions (phases: median call; whole step: mean, with its list rebuilds), \
             {} pairs per pass, {:.0} heap bytes/particle\n",
            self.version,
            self.dimension,
            self.resolution,
            self.particles,
            self.threads,
            self.simd,
            self.list,
            self.steps,
            self.pairs_per_pass,
            self.heap_bytes_per_particle
        );
        s += &format!(
            "{:<48} {:>12} {:>16} {:>14} {:>12}\n",
            "phase", "ms/call", "particles/s", "pairs/s", "ns/pair/core"
        );
        for p in &self.phases {
            s += &format!(
                "{:<48} {:>12.3} {:>16.3e} {:>14.3e} {:>12.2}\n",
                p.name,
                p.seconds_per_call * 1e3,
                p.particles_per_s,
                p.pairs_per_s,
                p.ns_per_pair_per_core
            );
        }
        s
    }
}

/// `deltasph bench --ranks N`: whole RK4 steps of the δ-SPH drop on N virtual ranks × 1 thread
/// against 1 process × N threads (the same bits: checked here too).
#[derive(Clone, Debug, serde::Serialize)]
pub struct RanksBench {
    pub resolution: u32,
    pub particles: usize,
    pub ranks: usize,
    pub steps: usize,
    /// Particle-steps per second: one process with `ranks` threads, and the ranks.
    pub threads_rate: f64,
    pub ranks_rate: f64,
    /// ranks_rate / threads_rate.
    pub efficiency: f64,
    /// Halo particles per rank (mean) at the end, and the owned ones.
    pub halo_per_rank: f64,
    pub owned_per_rank: f64,
    /// Bytes sent per rank and step (mean): halo refreshes, and re-sorts (migration + halo).
    pub refresh_bytes_per_step: f64,
    pub resort_bytes_per_step: f64,
    /// Milliseconds per step and rank (mean) in halo refreshes and in re-sorts (waits for the
    /// slower rank included), and the whole step.
    pub refresh_ms_per_step: f64,
    pub resort_ms_per_step: f64,
    pub step_ms: f64,
    /// Pair interactions per step (inside the support): one process, and summed over the ranks
    /// (the halo targets' pairs included: the redundant work of the decomposition).
    pub pairs_one: f64,
    pub pairs_ranks: f64,
    pub identical: bool,
    /// The halo mode (`DELTASPH_HALO`): deep or shallow.
    pub halo: String,
    /// How the cells are shared (`DELTASPH_DECOMPOSITION`), as asked → as cut (`auto → slabs`).
    pub decomposition: String,
    /// Per rank: milliseconds per step in halo refreshes (what it waited for the others shows
    /// here) and its share of the pair interactions (the load balance of the passes).
    pub refresh_ms_by_rank: Vec<f64>,
    pub pair_share_by_rank: Vec<f64>,
}

impl RanksBench {
    pub fn table(&self) -> String {
        format!(
            "deltasph bench --ranks {}: δ-SPH drop (2D), R/Δx = {}, {} particles, {} steps \
             (after 5 warm-up steps)\n\
             1 process × {} threads: {:.3e} particle-steps/s\n\
             {} ranks × 1 thread:    {:.3e} particle-steps/s ({:.1}% of the threads)\n\
             per rank: {:.0} owned, {:.0} halo particles ({:.1}% extra, {} halo, {}); sent per step \
             {:.0} B (halo refresh) + {:.0} B (re-sorts, averaged)\n\
             time per step and rank: {:.3} ms halo refresh + {:.3} ms re-sorts (averaged) of \
             {:.2} ms\n\
             pair interactions per step: {:.4e} on one process, {:.4e} summed over the ranks \
             ({:+.1}%: the halo targets)\n\
             by rank: refresh ms/step {}; share of the pairs {}\n\
             energy rows and final state identical: {}\n",
            self.ranks,
            self.resolution,
            self.particles,
            self.steps,
            self.ranks,
            self.threads_rate,
            self.ranks,
            self.ranks_rate,
            100.0 * self.efficiency,
            self.owned_per_rank,
            self.halo_per_rank,
            100.0 * self.halo_per_rank / self.owned_per_rank.max(1.0),
            self.halo,
            self.decomposition,
            self.refresh_bytes_per_step,
            self.resort_bytes_per_step,
            self.refresh_ms_per_step,
            self.resort_ms_per_step,
            self.step_ms,
            self.pairs_one,
            self.pairs_ranks,
            100.0 * (self.pairs_ranks / self.pairs_one - 1.0),
            list(&self.refresh_ms_by_rank, 3),
            list(&self.pair_share_by_rank, 4),
            self.identical
        )
    }
}

/// `[a, b, …]` with `digits` decimals.
fn list(xs: &[f64], digits: usize) -> String {
    let items: Vec<String> = xs.iter().map(|x| format!("{x:.digits$}")).collect();
    format!("[{}]", items.join(", "))
}

/// `deltasph bench --ranks N`: whole RK4 steps of the 2D δ-SPH drop on N virtual ranks of one
/// thread each against one process of N threads (and whether they end in the same state).
pub fn bench_ranks(resolution: u32, steps: usize, ranks: usize) -> anyhow::Result<RanksBench> {
    let sets = vec![
        (
            "resolution".to_string(),
            toml::Value::Integer(resolution as i64),
        ),
        ("scheme".to_string(), toml::Value::String("delta".into())),
    ];
    let cfg = load_case("oscillating_drop", &sets)?;
    let warm = 5;
    let pool = rayon::ThreadPoolBuilder::new().num_threads(ranks).build()?;
    let one = pool.install(|| one_process_bench(&cfg, warm, steps))?;
    let outs = virtual_ranks_bench(&cfg, ranks, warm, steps)?;
    let wall = outs[0].wall;
    let mean = |k: usize| outs.iter().map(|o| o.stats[k]).sum::<f64>() / ranks as f64;
    let identical = outs
        .iter()
        .all(|o| o.ledger == one.ledger && o.particles == one.particles);
    let particles = one.particles.len();
    let ranks_rate = (particles * steps) as f64 / wall;
    Ok(RanksBench {
        resolution,
        particles,
        ranks,
        steps,
        threads_rate: one.rate,
        ranks_rate,
        efficiency: ranks_rate / one.rate,
        owned_per_rank: mean(0),
        halo_per_rank: mean(1),
        refresh_bytes_per_step: mean(2),
        resort_bytes_per_step: mean(3),
        refresh_ms_per_step: mean(4),
        resort_ms_per_step: mean(5),
        step_ms: 1e3 * wall / steps as f64,
        pairs_one: one.pairs_per_step,
        pairs_ranks: mean(6) * ranks as f64,
        identical,
        halo: crate::dist::HaloMode::from_env().name().to_string(),
        decomposition: outs[0].decomposition.clone(),
        refresh_ms_by_rank: outs.iter().map(|o| o.stats[4]).collect(),
        pair_share_by_rank: outs
            .iter()
            .map(|o| o.stats[6] / (mean(6) * ranks as f64))
            .collect(),
    })
}

/// The one-process reference of [`bench_ranks`]: its particle-steps per second, its end state,
/// its pair interactions per step.
struct OneProcess {
    rate: f64,
    ledger: crate::energy::EnergyLedger,
    particles: crate::particles::Particles<2>,
    pairs_per_step: f64,
}

/// `steps` whole steps of the drop `cfg` in this process (after `warm` steps), on the current
/// thread pool.
fn one_process_bench(cfg: &DropConfig, warm: usize, steps: usize) -> anyhow::Result<OneProcess> {
    let mut sim = crate::run::drop_simulation(cfg)?;
    for _ in 0..warm {
        sim.step(None)?;
    }
    let p0 = sim.stats.pair_interactions;
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        sim.step(None)?;
    }
    let rate = (sim.particles.len() * steps) as f64 / t0.elapsed().as_secs_f64();
    Ok(OneProcess {
        rate,
        ledger: sim.ledger,
        particles: sim.particles.clone(),
        pairs_per_step: (sim.stats.pair_interactions - p0) as f64 / steps as f64,
    })
}

/// One rank of [`bench_ranks`]: the slowest rank's wall seconds, its end state (gathered), its
/// statistics per step (owned, halo, refresh and re-sort bytes, refresh and re-sort ms, pairs)
/// and the decomposition as asked → as cut.
struct RankOut {
    wall: f64,
    ledger: crate::energy::EnergyLedger,
    particles: crate::particles::Particles<2>,
    stats: [f64; 7],
    decomposition: String,
}

/// The same steps on `ranks` virtual ranks of one thread each (threads of this process).
fn virtual_ranks_bench(
    cfg: &DropConfig,
    ranks: usize,
    warm: usize,
    steps: usize,
) -> anyhow::Result<Vec<RankOut>> {
    use crate::comm::{Comm, VirtualWorld};
    use std::sync::Arc;
    let world = VirtualWorld::ranks(ranks);
    let outs: Vec<anyhow::Result<RankOut>> = std::thread::scope(|s| {
        let hs: Vec<_> = world
            .into_iter()
            .map(|c| {
                s.spawn(move || -> anyhow::Result<RankOut> {
                    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
                    pool.install(|| {
                        let comm: Arc<dyn Comm> = Arc::new(c);
                        rank_bench(cfg, comm, warm, steps)
                    })
                })
            })
            .collect();
        hs.into_iter()
            .map(|h| h.join().expect("rank thread"))
            .collect()
    });
    outs.into_iter().collect()
}

/// One rank's part of [`virtual_ranks_bench`] (collective).
fn rank_bench(
    cfg: &DropConfig,
    comm: std::sync::Arc<dyn crate::comm::Comm>,
    warm: usize,
    steps: usize,
) -> anyhow::Result<RankOut> {
    let per_step = |pairs: u64| pairs as f64 / steps as f64;
    let mut sim = crate::run::drop_simulation_distributed(
        cfg,
        comm.clone(),
        crate::dist::Partition::Balanced,
    )?;
    for _ in 0..warm {
        sim.step(None)?;
    }
    let (r0, s0, tr0, ts0) = {
        let d = sim.decomposition().expect("distributed");
        let (b, t) = d.refresh_stats();
        (b, d.bytes_resort, t, d.seconds_resort)
    };
    let p0 = sim.stats.pair_interactions;
    comm.any(false); // start together
    let t0 = std::time::Instant::now();
    for _ in 0..steps {
        sim.step(None)?;
    }
    let mut wall = [t0.elapsed().as_secs_f64()];
    comm.max(&mut wall);
    let d = sim.decomposition().expect("distributed");
    let (br, sr) = d.refresh_stats();
    let (asked, cut) = d.decomposition();
    let decomposition = format!("{} → {}", asked.name(), cut.name());
    let stats = [
        d.owned as f64,
        d.halo() as f64,
        (br - r0) as f64 / steps as f64,
        (d.bytes_resort - s0) as f64 / steps as f64,
        1e3 * (sr - tr0) / steps as f64,
        1e3 * (d.seconds_resort - ts0) / steps as f64,
        per_step(sim.stats.pair_interactions - p0),
    ];
    Ok(RankOut {
        wall: wall[0],
        ledger: sim.ledger,
        particles: sim.gathered().into_owned(),
        stats,
        decomposition,
    })
}
