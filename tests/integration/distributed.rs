//! Distributed runs on virtual ranks (threads of this process, `deltasph::comm::VirtualWorld`):
//! for P = 1–4 ranks and several partitions, every rank's energy rows and the final particle
//! state are those of the single-process run, bit for bit (docs/physics.md §12).

use deltasph::cases::registry::{load_case, load_impact};
use deltasph::comm::{Comm, VirtualWorld};
use deltasph::dist::{Decomposition, HaloMode, Partition};
use deltasph::io::config::parse_override;
use deltasph::particles::Particles;
use deltasph::run::{
    drop_simulation, drop_simulation_distributed, impact_simulation, impact_simulation_distributed,
};
use deltasph::sim::Simulation;
use std::sync::Arc;

/// One energy row as bits: t, Δt, E_k, E_p, E_C, the four heats and the four powers.
type Row = [u64; 13];

fn row(sim: &Simulation<2>) -> Row {
    let l = &sim.ledger;
    let e = &l.energies;
    let p = &l.powers;
    [
        sim.t,
        sim.last_dt,
        e.e_k,
        e.e_p,
        e.e_c,
        l.q_delta,
        l.q_nu,
        l.q_s,
        l.q_s_hat,
        p.p_delta,
        p.p_nu,
        p.p_s,
        p.p_s_hat,
    ]
    .map(f64::to_bits)
}

fn overrides(sets: &[&str]) -> Vec<(String, toml::Value)> {
    sets.iter().map(|s| parse_override(s).unwrap()).collect()
}

/// Rows of `steps` steps and the final state, in one process.
fn single(mut sim: Simulation<2>, steps: usize) -> (Vec<Row>, Particles<2>, u64) {
    let mut rows = Vec::new();
    for _ in 0..steps {
        sim.step(None).unwrap();
        sim.evaluate().unwrap();
        rows.push(row(&sim));
    }
    (rows, sim.particles.clone(), sim.stats.mid_step_rebuilds)
}

/// `f` on each of `n` virtual ranks (a thread each, one worker thread per rank); the results in
/// rank order.
fn on_ranks<T: Send>(n: usize, f: impl Fn(Arc<dyn Comm>) -> T + Sync) -> Vec<T> {
    let f = &f;
    std::thread::scope(|s| {
        let hs: Vec<_> = VirtualWorld::ranks(n)
            .into_iter()
            .map(|c| {
                s.spawn(move || {
                    let pool = rayon::ThreadPoolBuilder::new()
                        .num_threads(1)
                        .build()
                        .unwrap();
                    pool.install(|| f(Arc::new(c)))
                })
            })
            .collect();
        hs.into_iter().map(|h| h.join().unwrap()).collect()
    })
}

/// Options of a quiet run into `root/d` without particle files.
fn quiet_into(root: &std::path::Path, d: &str) -> deltasph::run::RunOptions {
    deltasph::run::RunOptions {
        out: root.join(d),
        quiet: true,
        particles_csv: false,
        snapshot_times: Vec::new(),
    }
}

/// [`single`] on `p` virtual ranks: every rank's rows, the gathered final state and its owned
/// count.
fn ranks(
    p: usize,
    build: impl Fn(Arc<dyn Comm>) -> Simulation<2> + Sync,
    steps: usize,
) -> Vec<(Vec<Row>, Particles<2>, usize)> {
    on_ranks(p, |c| {
        let mut sim = build(c);
        let mut rows = Vec::new();
        for _ in 0..steps {
            sim.step(None).unwrap();
            sim.evaluate().unwrap();
            rows.push(row(&sim));
        }
        (rows, sim.gathered().into_owned(), sim.owned())
    })
}

fn check(
    what: &str,
    reference: &(Vec<Row>, Particles<2>, u64),
    got: &[(Vec<Row>, Particles<2>, usize)],
) {
    let n: usize = got.iter().map(|g| g.2).sum();
    assert_eq!(n, reference.1.len(), "{what}: owned counts add up");
    for (r, (rows, p, owned)) in got.iter().enumerate() {
        assert!(
            got.len() == 1 || *owned < reference.1.len(),
            "{what}: rank {r} owns everything"
        );
        for (k, (a, b)) in rows.iter().zip(&reference.0).enumerate() {
            assert_eq!(a, b, "{what}: rank {r}, energy row {k} differs");
        }
        assert_eq!(p, &reference.1, "{what}: rank {r}, final particles differ");
    }
}

#[test]
fn drop_on_virtual_ranks_is_the_single_process_run_bit_for_bit() {
    // a thin skin forces list rebuilds inside the steps (between the RK4 stages)
    for (integrator, skin) in [("rk4", "0.3"), ("symplectic", "0.3"), ("rk4", "0.01")] {
        let sets = overrides(&[
            "resolution=16",
            "scheme=delta",
            &format!("integrator={integrator}"),
            &format!("skin_over_h={skin}"),
        ]);
        let cfg = load_case("oscillating_drop", &sets).unwrap();
        let steps = 40;
        let reference = single(drop_simulation(&cfg).unwrap(), steps);
        if skin == "0.01" {
            assert!(reference.2 > 5, "mid-step rebuilds: {}", reference.2);
        }
        let partitions = [
            (1, Partition::Balanced),
            (2, Partition::Balanced),
            (3, Partition::Balanced),
            (3, Partition::Fractions(vec![0.2, 0.5, 0.3])),
            (4, Partition::Fractions(vec![0.4, 0.1, 0.1, 0.4])),
        ];
        for (p, part) in partitions {
            for (mode, how) in [
                (HaloMode::Shallow, Decomposition::Slabs),
                (HaloMode::Deep, Decomposition::Slabs),
                (HaloMode::Shallow, Decomposition::Curve),
                (HaloMode::Deep, Decomposition::Curve),
            ] {
                let got = ranks(
                    p,
                    |c| {
                        let mut sim = drop_simulation_distributed(&cfg, c, part.clone()).unwrap();
                        sim.set_halo_mode(mode);
                        sim.set_decomposition(how);
                        sim
                    },
                    steps,
                );
                let what = format!(
                    "drop {integrator} skin {skin}, {p} ranks, {part:?}, {mode:?} halo, {how:?}"
                );
                check(&what, &reference, &got);
            }
        }
    }
}

#[test]
fn impact_on_virtual_ranks_migrates_across_the_cut_bit_for_bit() {
    // the slabs are cut along y: the patches meet at x = 0 and squirt out along ±y, across the
    // cuts (particles migrate at every re-sort)
    let sets = overrides(&["resolution=16", "scheme=delta"]);
    let cfg = load_impact("patch_impact", &sets).unwrap();
    let steps = 60;
    let reference = single(impact_simulation(&cfg).unwrap(), steps);
    for (p, part, how) in [
        (2, Partition::Balanced, Decomposition::Slabs),
        (
            4,
            Partition::Fractions(vec![0.1, 0.4, 0.4, 0.1]),
            Decomposition::Slabs,
        ),
        (3, Partition::Balanced, Decomposition::Curve),
        (
            4,
            Partition::Fractions(vec![0.1, 0.4, 0.4, 0.1]),
            Decomposition::Curve,
        ),
    ] {
        let got = ranks(
            p,
            |c| {
                let mut sim = impact_simulation_distributed(&cfg, c, part.clone()).unwrap();
                sim.set_decomposition(how);
                sim
            },
            steps,
        );
        check(
            &format!("impact, {p} ranks, {part:?}, {how:?}"),
            &reference,
            &got,
        );
    }
}

/// The impact turned by 90°: the patches move along ±y and meet at y = 0, so that the slabs'
/// cuts (along y) lie across the impact: parallel to the contact plane, on it for two equal
/// ranks.
fn turned_impact(cfg: &deltasph::cases::registry::ImpactConfig) -> Simulation<2> {
    use deltasph::cases::patch_impact::{impact_geometry, impact_physics};
    use deltasph::math::Vector;
    let turn = |v: Vector<2>| Vector([v[1], v[0]]);
    let phys = impact_physics(cfg);
    let geo = impact_geometry(cfg);
    let mut p = geo.particles();
    for i in 0..p.len() {
        p.pos[i] = turn(p.pos[i]);
        p.vel[i] = turn(p.vel[i]);
    }
    let (lo, hi) = geo.domain_bound(3.0, phys.h());
    deltasph::cases::simulation(phys, p, &cfg.numerics(), (turn(lo), turn(hi))).unwrap()
}

#[test]
fn impact_cut_across_its_contact_plane_is_the_single_process_run_bit_for_bit() {
    // the cut at the contact plane (2 equal ranks: each patch on its own rank, the
    // impact through the halo) and cuts inside the patches, parallel to it, which the
    // particles cross as the patches advance (migration along the impact)
    let sets = overrides(&["resolution=16", "scheme=delta"]);
    let cfg = load_impact("patch_impact", &sets).unwrap();
    let steps = 60;
    let reference = single(turned_impact(&cfg), steps);
    let n = reference.1.len();
    for (p, part) in [
        (2, Partition::Balanced),
        (3, Partition::Fractions(vec![0.3, 0.4, 0.3])),
        (4, Partition::Balanced),
    ] {
        let got = on_ranks(p, |c| {
            let mut sim = turned_impact(&cfg).into_rank(c, part.clone()).unwrap();
            // the owned particles' sides of the contact plane at the start
            let lo = sim.particles.pos[..sim.owned()]
                .iter()
                .filter(|x| x[1] < 0.0)
                .count();
            let start = (sim.owned(), lo);
            let mut rows = Vec::new();
            for _ in 0..steps {
                sim.step(None).unwrap();
                sim.evaluate().unwrap();
                rows.push(row(&sim));
            }
            (rows, sim.gathered().into_owned(), sim.owned(), start)
        });
        if p == 2 {
            // each rank owns one patch: the cut is the contact plane
            for (r, g) in got.iter().enumerate() {
                assert_eq!(g.3.0, n / 2, "rank {r} owns {} of {n}", g.3.0);
                assert!(
                    g.3.1 == 0 || g.3.1 == n / 2,
                    "rank {r}: {} below y = 0",
                    g.3.1
                );
            }
        } else {
            // particles changed ranks (they cross the cuts inside the patches)
            assert!(
                got.iter().any(|g| g.2 != g.3.0),
                "{p} ranks, {part:?}: no particle migrated"
            );
        }
        let got: Vec<_> = got.into_iter().map(|g| (g.0, g.1, g.2)).collect();
        check(
            &format!("turned impact, {p} ranks, {part:?}"),
            &reference,
            &got,
        );
    }
}

#[test]
fn the_command_line_refuses_to_run_as_several_mpi_ranks() {
    for var in ["OMPI_COMM_WORLD_SIZE", "PMI_SIZE"] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_deltasph"))
            .args(["cases"])
            .env(var, "2")
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1), "{var}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("MPI launcher with 2 ranks"), "{var}: {err}");
    }
    // one rank is one process: allowed
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_deltasph"))
        .args(["cases"])
        .env("OMPI_COMM_WORLD_SIZE", "1")
        .output()
        .unwrap();
    assert!(out.status.success());
}

#[test]
fn a_divergence_on_one_rank_stops_every_rank_with_the_single_process_message() {
    // a time step 30× the stable one: the drop blows up within a few steps
    let sets = overrides(&["resolution=16", "scheme=delta", "dt=0.05"]);
    let cfg = load_case("oscillating_drop", &sets).unwrap();
    let run = |mut sim: Simulation<2>| -> (u64, String) {
        for _ in 0..200 {
            if let Err(e) = sim.step(None) {
                return (sim.step, e.to_string());
            }
        }
        panic!("the run did not diverge");
    };
    let reference = run(drop_simulation(&cfg).unwrap());
    let got = on_ranks(3, |c| {
        run(drop_simulation_distributed(&cfg, c, Partition::Balanced).unwrap())
    });
    for (r, g) in got.iter().enumerate() {
        assert_eq!(g, &reference, "rank {r}");
    }
}

#[test]
fn a_distributed_run_writes_the_files_of_the_one_process_run() {
    use deltasph::run::{resume_with, run_case, run_case_on};
    let sets = overrides(&[
        "resolution=14",
        "periods=0.25",
        "threads=1",
        "snapshot_every=0.5",
    ]);
    let cfg = deltasph::cases::registry::load("oscillating_drop", &sets).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| quiet_into(tmp.path(), d);
    let one = run_case(&cfg, &opts("one")).unwrap();
    let sums = on_ranks(3, |c| run_case_on(&cfg, &opts("three"), c).unwrap());
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    for f in ["energy.csv", "probes.csv", "config.toml"] {
        assert!(read("one", f) == read("three", f), "{f} differs");
    }
    let json: serde_json::Value = serde_json::from_slice(&read("three", "summary.json")).unwrap();
    assert_eq!(json["ranks"], 3);
    assert_eq!(json["particles"], one.particles);
    assert_eq!(json["status"], "completed");
    for s in &sums {
        assert_eq!(s.steps, one.steps);
    }
    // ParaView: the same snapshot times, each in 3 pieces holding every particle once
    let pvd = |d: &str| String::from_utf8(read(d, "particles.pvd")).unwrap();
    assert_eq!(
        pvd("one").replace(".vtu", ""),
        pvd("three").replace(".pvtu", "")
    );
    let snaps = pvd("three").matches(".pvtu").count();
    assert!(snaps >= 3, "{snaps} snapshots");
    for k in 0..snaps {
        let index = String::from_utf8(read("three", &format!("particles/{k:06}.pvtu"))).unwrap();
        let mut points = 0;
        for r in 0..3 {
            let piece = format!("{k:06}_{r}.vtu");
            assert!(index.contains(&piece), "{index}");
            let v = read("three", &format!("particles/{piece}"));
            let head = String::from_utf8_lossy(&v[..400.min(v.len())]).to_string();
            let n: usize = head
                .split("NumberOfPoints=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap()
                .parse()
                .unwrap();
            points += n;
        }
        assert_eq!(
            points, one.particles,
            "snapshot {k}: the pieces hold every particle"
        );
    }
    // the checkpoint of the distributed run resumes in one process as the one-process run's
    let longer = overrides(&["periods=0.4"]);
    resume_with(&tmp.path().join("one"), true, &longer).unwrap();
    resume_with(&tmp.path().join("three"), true, &longer).unwrap();
    for f in ["energy.csv", "probes.csv"] {
        assert!(
            read("one", f) == read("three", f),
            "{f} differs after the resume"
        );
    }
}

#[test]
fn a_checkpoint_written_on_two_ranks_resumes_on_three_as_the_uninterrupted_run() {
    use deltasph::run::{resume_on, run_case, run_case_on};
    // the uninterrupted run lands on the checkpoint time t = 1.2 as the stopped one does
    let base = [
        "resolution=14",
        "threads=1",
        "checkpoint_every=1.2",
        "scheme=delta",
    ];
    let load = |extra: &str| {
        let mut sets = base.to_vec();
        sets.push(extra);
        deltasph::cases::registry::load("oscillating_drop", &overrides(&sets)).unwrap()
    };
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| quiet_into(tmp.path(), d);
    run_case(&load("t_end=2"), &opts("uninterrupted")).unwrap();
    let stopped = load("t_end=1.2");
    on_ranks(2, |c| run_case_on(&stopped, &opts("resumed"), c).unwrap());
    let longer = overrides(&["t_end=2"]);
    let dir = tmp.path().join("resumed");
    on_ranks(3, |c| resume_on(&dir, true, &longer, Some(c)).unwrap());
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    for f in ["energy.csv", "probes.csv"] {
        assert!(
            read("uninterrupted", f) == read("resumed", f),
            "{f}: 2 ranks, then resumed on 3, differs from the uninterrupted run"
        );
    }
}

#[test]
fn every_cell_has_one_owner_and_every_halo_is_complete() {
    use deltasph::dist::Domain;
    use deltasph::math::Vector;
    // a jittered lattice with a hole and a far cluster (empty rows between slabs)
    let mut all = Particles::<2>::default();
    let mut seed = 12345u64;
    let mut rnd = || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for i in 0..40 {
        for j in 0..60 {
            if (15..25).contains(&i) && (20..30).contains(&j) {
                continue;
            }
            let y = if j < 45 { j as f64 } else { j as f64 + 30.0 };
            all.push(
                Vector([i as f64 + 0.4 * rnd(), y + 0.4 * rnd()]),
                Vector::ZERO,
                1.0,
                1.0,
            );
        }
    }
    let cell = 4.6;
    for (p, part, how) in [
        (2, Partition::Balanced, Decomposition::Slabs),
        (
            3,
            Partition::Fractions(vec![0.5, 0.2, 0.3]),
            Decomposition::Slabs,
        ),
        (4, Partition::Balanced, Decomposition::Slabs),
        (3, Partition::Balanced, Decomposition::Curve),
        (
            4,
            Partition::Fractions(vec![0.4, 0.1, 0.2, 0.3]),
            Decomposition::Curve,
        ),
        (7, Partition::Balanced, Decomposition::Curve),
        (6, Partition::Balanced, Decomposition::Auto),
    ] {
        let all = &all;
        let got = on_ranks(p, |c| {
            let (mut d, mut mine) = Domain::new(c, part.clone(), all.clone());
            d.set_decomposition(how);
            let frame = d.resort(&mut mine, cell, None).unwrap();
            // the halo holds every particle within the list radius of an owned one
            // (brute force over the whole set) and within the mode's rows
            let local: std::collections::HashSet<u32> = mine.id.iter().copied().collect();
            let mut missing = 0;
            for i in 0..d.owned {
                for j in 0..all.len() {
                    if (all.pos[j] - mine.pos[i]).norm() < 3.0 * cell && !local.contains(&all.id[j])
                    {
                        missing += 1;
                    }
                }
            }
            // the halo is stored by depth: the targets of a pass with k passes after it are
            // the owned particles and (k ≥ 1) the halo within k + 1 cells of an owned
            // particle's cell (Chebyshev distance in cells, brute force), a prefix
            let owned_cells: Vec<[usize; 2]> = mine.pos[..d.owned]
                .iter()
                .map(|x| frame.coords(*x))
                .collect();
            let depth = |x: Vector<2>| {
                let c = frame.coords(x);
                owned_cells
                    .iter()
                    .map(|o| c[0].abs_diff(o[0]).max(c[1].abs_diff(o[1])))
                    .min()
                    .unwrap_or(usize::MAX)
            };
            // the halo holds every particle within the mode's rows of cells
            let rows_ = d.halo_mode().rows();
            let mut outside = 0;
            for j in 0..all.len() {
                if depth(all.pos[j]) <= rows_ && !local.contains(&all.id[j]) {
                    outside += 1;
                }
            }
            assert_eq!(
                outside, 0,
                "{p} ranks, {how:?}: halo misses particles within its rows"
            );
            let n = mine.len();
            let rows = d.halo_mode().rows();
            assert!(
                mine.pos.iter().all(|x| depth(*x) <= rows),
                "{p} ranks, {how:?}: halo too deep"
            );
            for k in 0..rows {
                let m = d.scope().targets(k, n);
                match d.halo_mode() {
                    // a shallow halo: every pass computes the owned particles only
                    HaloMode::Shallow => assert_eq!(m, d.owned, "{p} ranks: pass depth {k}"),
                    HaloMode::Deep => {
                        let within = if k == 0 { 0 } else { k + 1 };
                        for (j, x) in mine.pos.iter().enumerate() {
                            assert_eq!(
                                j < m,
                                depth(*x) <= within,
                                "{p} ranks: pass depth {k}, particle {j}"
                            );
                        }
                    }
                }
            }
            let restricted = d.scope().targets(1, n) < n;
            let cells: Vec<usize> = mine.pos[..d.owned]
                .iter()
                .map(|x| frame.index(*x))
                .collect();
            (
                mine.id[..d.owned].to_vec(),
                cells,
                missing,
                restricted,
                frame.dims[0],
            )
        });
        assert!(
            got.iter().any(|g| g.3),
            "{p} ranks: the targets of a pass are a restriction of the local particles"
        );
        let mut ids: Vec<u32> = got.iter().flat_map(|g| g.0.clone()).collect();
        ids.sort_unstable();
        assert_eq!(ids, all.id, "{p} ranks: every particle owned exactly once");
        for (r, g) in got.iter().enumerate() {
            assert_eq!(
                g.2, 0,
                "{p} ranks: rank {r} misses neighbours within 3 cells"
            );
            for (q, h) in got.iter().enumerate().skip(r + 1) {
                let a: std::collections::HashSet<_> = g.1.iter().collect();
                assert!(
                    h.1.iter().all(|c| !a.contains(c)),
                    "{p} ranks: ranks {r} and {q} own particles of the same cell"
                );
            }
        }
        assert!(
            got.iter().all(|g| !g.0.is_empty()),
            "{p} ranks: an empty rank"
        );
        if how == Decomposition::Curve {
            // the curve's pieces are not slabs: some row of cells has two owners
            let width = got[0].4;
            let row_owners = |row: usize| {
                got.iter()
                    .filter(|g| g.1.iter().any(|c| c / width == row))
                    .count()
            };
            assert!(
                (0..100).any(|row| row_owners(row) > 1),
                "{p} ranks: the curve cut only whole rows"
            );
        }
    }
}

#[test]
fn a_distributed_run_with_walls_writes_the_one_process_files_wall_forces_included() {
    // the dam break against a wall: images of owned and halo particles, the wall powers and
    // the per-wall forces summed exactly over the ranks
    use deltasph::run::{run_case, run_case_on};
    let sets = overrides(&["resolution=16", "t_end=3", "threads=1"]);
    let cfg = deltasph::cases::registry::load("dam_break_wall", &sets).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| quiet_into(tmp.path(), d);
    run_case(&cfg, &opts("one")).unwrap();
    on_ranks(3, |c| run_case_on(&cfg, &opts("three"), c).unwrap());
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    for f in ["energy.csv", "probes.csv", "wall_forces.csv"] {
        assert!(read("one", f) == read("three", f), "{f} differs");
    }
    let forces = String::from_utf8(read("three", "wall_forces.csv")).unwrap();
    assert!(
        forces.starts_with("t,y0_Fx,y0_Fy,x0_Fx,x0_Fy,x1_Fx,x1_Fy\n"),
        "{forces}"
    );
}

#[test]
fn the_hilbert_curve_visits_every_cell_once_through_face_neighbours() {
    use deltasph::dist::hilbert_index;
    fn check<const D: usize>(bits: u32) {
        let side = 1usize << bits;
        let cells = side.pow(D as u32);
        let mut at = vec![usize::MAX; cells];
        for c in 0..cells {
            let mut x = [0usize; D];
            let mut rest = c;
            for v in x.iter_mut() {
                *v = rest % side;
                rest /= side;
            }
            let h = hilbert_index(x, bits) as usize;
            assert!(h < cells, "D = {D}, bits = {bits}: index {h} out of range");
            assert_eq!(at[h], usize::MAX, "D = {D}, bits = {bits}: index {h} twice");
            at[h] = c;
        }
        let coords =
            |c: usize| -> Vec<usize> { (0..D).map(|k| (c / side.pow(k as u32)) % side).collect() };
        for h in 1..cells {
            let (a, b) = (coords(at[h - 1]), coords(at[h]));
            let steps: usize = a.iter().zip(&b).map(|(x, y)| x.abs_diff(*y)).sum();
            assert_eq!(steps, 1, "D = {D}, bits = {bits}: {a:?} → {b:?} at {h}");
        }
    }
    for bits in 1..=5 {
        check::<2>(bits);
    }
    for bits in 1..=4 {
        check::<3>(bits);
    }
}

#[test]
fn a_distributed_run_writes_the_particle_files_of_the_one_process_run() {
    // what `reproduce` asks of a run: the initial, final and snapshot particle tables
    use deltasph::run::{run_case, run_case_on};
    let sets = overrides(&["resolution=14", "periods=0.3", "threads=1"]);
    let cfg = deltasph::cases::registry::load("oscillating_drop", &sets).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| deltasph::run::RunOptions {
        out: tmp.path().join(d),
        quiet: true,
        particles_csv: true,
        snapshot_times: vec![0.4, 0.9],
    };
    run_case(&cfg, &opts("one")).unwrap();
    on_ranks(3, |c| run_case_on(&cfg, &opts("three"), c).unwrap());
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    for f in [
        "particles_initial.csv",
        "particles_snap000.csv",
        "particles_snap001.csv",
        "particles_final.csv",
        "snapshots.csv",
        "energy.csv",
    ] {
        assert!(read("one", f) == read("three", f), "{f} differs");
    }
}

#[test]
fn a_study_on_virtual_ranks_writes_the_files_of_the_one_process_study() {
    // `deltasph reproduce` under mpirun: every run of the study on the ranks (fig 1 needs the
    // particle tables of its run), rank 0 writing the files and drawing the figure
    use deltasph::reproduce::{ReproduceOptions, Study, reproduce, reproduce_on};
    let tmp = tempfile::tempdir().unwrap();
    let opts = |d: &str| ReproduceOptions {
        study: Study::parse("drop").unwrap(),
        out: tmp.path().join(d),
        quick: true,
        figure: Some(1),
        threads: 1,
        dry_run: false,
    };
    let one = reproduce(&opts("one")).unwrap();
    let got = on_ranks(2, |c| reproduce_on(&opts("two"), Some(c)).unwrap());
    assert!(got[1].is_empty(), "only rank 0 draws");
    let names = |v: &[std::path::PathBuf], root: &str| -> Vec<String> {
        v.iter()
            .map(|p| {
                p.strip_prefix(tmp.path().join(root))
                    .unwrap()
                    .display()
                    .to_string()
            })
            .collect()
    };
    assert_eq!(names(&one, "one"), names(&got[0], "two"));
    let read = |d: &str, f: &str| std::fs::read(tmp.path().join(d).join(f)).unwrap();
    let run = "runs/delta_mid";
    let mut files: Vec<String> = std::fs::read_dir(tmp.path().join("one").join(run))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| f.ends_with(".csv"))
        .collect();
    files.sort();
    assert!(
        files.iter().any(|f| f.starts_with("particles_")),
        "{files:?}"
    );
    for f in &files {
        let f = format!("{run}/{f}");
        assert!(read("one", &f) == read("two", &f), "{f} differs");
    }
    for f in names(&one, "one").iter().filter(|f| f.ends_with(".csv")) {
        assert!(read("one", f) == read("two", f), "{f} differs");
    }
}
