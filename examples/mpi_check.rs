//! Under `mpirun -np P`: the oscillating drop and the patch impact run distributed over the P
//! ranks and, on every rank, in one process; the energy rows of every step and the final
//! particle state must agree bit for bit. Exits with 1 (on every rank) if they do not.
//!
//! ```text
//! cargo build --release --features mpi --example mpi_check
//! mpirun --allow-run-as-root --oversubscribe --bind-to none -np 3 \
//!     target/release/examples/mpi_check [THREADS_PER_RANK]
//! ```

use deltasph::cases::registry::{load_case, load_impact};
use deltasph::comm::{Comm, mpi_world};
use deltasph::dist::Partition;
use deltasph::io::config::parse_override;
use deltasph::run::{
    drop_simulation, drop_simulation_distributed, impact_simulation, impact_simulation_distributed,
};
use deltasph::sim::Simulation;
use std::sync::Arc;

fn row(sim: &Simulation<2>) -> Vec<u64> {
    let l = &sim.ledger;
    let (e, p) = (&l.energies, &l.powers);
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
    .iter()
    .map(|x| x.to_bits())
    .collect()
}

fn rows(sim: &mut Simulation<2>, steps: usize) -> Vec<Vec<u64>> {
    (0..steps)
        .map(|_| {
            sim.step(None).expect("step");
            sim.evaluate().expect("evaluation");
            row(sim)
        })
        .collect()
}

fn main() {
    let threads: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("threads per rank"))
        .unwrap_or(1);
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build_global()
        .expect("thread pool");
    let world: Arc<dyn Comm> = Arc::new(mpi_world().expect("MPI initializes"));
    let (rank, size) = (world.rank(), world.size());
    let set = |s: &[&str]| -> Vec<_> { s.iter().map(|s| parse_override(s).unwrap()).collect() };
    let steps = 40;
    let mut ok = true;
    // the drop with a thin skin (list rebuilds inside the steps), then the impact, whose
    // particles cross the slab cuts; the last run keeps the communicator (MPI ends with it)
    let drop_cfg = load_case(
        "oscillating_drop",
        &set(&["resolution=16", "scheme=delta", "skin_over_h=0.05"]),
    )
    .unwrap();
    let impact = load_impact("patch_impact", &set(&["resolution=16", "scheme=delta"])).unwrap();
    // (the final state after the same calls as the distributed run's: the evaluation after
    // the last step may rebuild the list, re-sorting the particles)
    let mut single = drop_simulation(&drop_cfg).unwrap();
    let reference = rows(&mut single, steps);
    let reference_final = single.particles.clone();
    {
        let mut sim =
            drop_simulation_distributed(&drop_cfg, world.clone(), Partition::Balanced).unwrap();
        let got = rows(&mut sim, steps);
        let same_rows = got == reference;
        let same_state = *sim.gathered() == reference_final;
        if !(same_rows && same_state) {
            eprintln!("rank {rank}: drop differs (rows {same_rows}, state {same_state})");
            ok = false;
        }
    }
    let reference = rows(&mut impact_simulation(&impact).unwrap(), steps);
    let mut sim =
        impact_simulation_distributed(&impact, world.clone(), Partition::Balanced).unwrap();
    let got = rows(&mut sim, steps);
    if got != reference {
        eprintln!("rank {rank}: impact differs");
        ok = false;
    }
    drop(sim);
    let all_ok = !world.any(!ok);
    if rank == 0 {
        println!(
            "mpi_check: {size} ranks x {threads} threads: {}",
            if all_ok {
                "drop and impact bit-identical to the single-process run"
            } else {
                "DIFFERENT from the single-process run"
            }
        );
    }
    // (MPI is finalized when the last handle goes)
    drop(world);
    std::process::exit(if all_ok { 0 } else { 1 });
}
