//! Parallelism across processes: [`comm`] (the communicator of a run — one process, virtual
//! ranks on threads, MPI — with its exact reductions, the reductions' [`comm::Scope`] and the
//! halo links) and [`dist`] (the domain decomposition: slabs or a Hilbert curve of cells,
//! migration, the halo and its refresh). Threads inside a process are rayon's, in every pass.

pub mod comm;
pub mod dist;
