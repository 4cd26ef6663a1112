//! Communication between the ranks of a distributed run (docs/physics.md §12): a small trait
//! with the collectives the solver needs, and its backends:
//! - [`Alone`]: one process (every collective is the identity);
//! - [`VirtualWorld`]: ranks on threads of one process, for the tests of decomposition, halos
//!   and migration without MPI;
//! - `mpi_world` (behind the cargo feature `mpi`): the ranks of an `mpirun`, through the `mpi`
//!   crate (rsmpi) on the system's Open MPI.
//!
//! Everything is built on two collectives that every backend provides, [`Comm::allgather`] and
//! [`Comm::alltoall`], on byte buffers. Reductions gather every rank's contribution and combine
//! them in rank order (exact sums combine as integers), so their result is the same on every
//! rank and independent of the rank count.

use crate::boundary::periodic::Copies;
use crate::exact::{DIGITS, ExactSum};
use crate::math::Vector;
use std::sync::{Arc, Barrier, Mutex};

/// The collectives of a distributed run. Every method is collective: all ranks call it, in the
/// same order.
pub trait Comm: Send + Sync {
    /// This process's rank, 0 ≤ rank < [`Self::size`].
    fn rank(&self) -> usize;
    /// The number of ranks.
    fn size(&self) -> usize;
    /// Every rank's buffer, in rank order.
    fn allgather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>>;
    /// `send[q]` goes to rank q; returns what every rank sent to this one, in rank order.
    fn alltoall(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>>;
    /// [`Self::allgather`] of buffers of the same length on every rank (the reductions): no
    /// exchange of the lengths first (one MPI collective instead of two).
    fn allgather_fixed(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        self.allgather(bytes)
    }

    /// The exact sums of all ranks, term by term (an integer reduction of their digits).
    fn sum_exact(&self, sums: &mut [ExactSum]) {
        self.sum_exact_max(sums, &mut []);
    }

    /// [`Self::sum_exact`] of `sums` and [`Self::max`] of `xs` in one collective.
    fn sum_exact_max(&self, sums: &mut [ExactSum], xs: &mut [f64]) {
        if self.size() == 1 {
            return;
        }
        let mut buf = Vec::with_capacity(sums.len() * (DIGITS + 1) * 8 + xs.len() * 8);
        for s in sums.iter() {
            let (d, special) = s.digits();
            for x in d {
                buf.extend_from_slice(&x.to_le_bytes());
            }
            buf.extend_from_slice(&special.to_le_bytes());
        }
        let at = buf.len();
        buf.extend(xs.iter().flat_map(|x| x.to_le_bytes()));
        let all = self.allgather_fixed(buf);
        for (k, s) in sums.iter_mut().enumerate() {
            let mut d = [0i64; DIGITS];
            let mut special = 0.0f64;
            for b in &all {
                let mut r = Reader::at(b, k * (DIGITS + 1) * 8);
                for x in d.iter_mut() {
                    *x += r.i64();
                }
                special += r.f64();
            }
            *s = ExactSum::from_digits(d, special);
        }
        combine_from(&all, at, xs, f64::max);
    }

    /// The largest value of each entry over the ranks (NaN wins: a NaN anywhere is seen).
    fn max(&self, xs: &mut [f64]) {
        self.combine(xs, f64::max);
    }

    /// The smallest value of each entry over the ranks (NaN wins).
    fn min(&self, xs: &mut [f64]) {
        self.combine(xs, f64::min);
    }

    /// Combine each entry over the ranks in rank order with `f`.
    fn combine(&self, xs: &mut [f64], f: fn(f64, f64) -> f64) {
        if self.size() == 1 {
            return;
        }
        let buf: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
        let all = self.allgather_fixed(buf);
        combine_from(&all, 0, xs, f);
    }

    /// The integer sums over the ranks.
    fn sum_u64(&self, xs: &mut [u64]) {
        if self.size() == 1 {
            return;
        }
        let buf: Vec<u8> = xs.iter().flat_map(|x| x.to_le_bytes()).collect();
        let all = self.allgather_fixed(buf);
        for (k, x) in xs.iter_mut().enumerate() {
            *x = all.iter().map(|b| Reader::at(b, 8 * k).u64()).sum();
        }
    }

    /// True on every rank if `flag` is true on some rank.
    fn any(&self, flag: bool) -> bool {
        if self.size() == 1 {
            return flag;
        }
        self.allgather_fixed(vec![flag as u8])
            .iter()
            .any(|b| b[0] != 0)
    }
}

/// `xs[k]` combined with `f` over the f64 at byte `at + 8k` of every rank's buffer, in rank
/// order (NaN wins: a NaN anywhere is seen).
fn combine_from(all: &[Vec<u8>], at: usize, xs: &mut [f64], f: fn(f64, f64) -> f64) {
    for (k, x) in xs.iter_mut().enumerate() {
        let mut acc: Option<f64> = None;
        for b in all {
            let v = Reader::at(b, at + 8 * k).f64();
            acc = Some(match acc {
                None => v,
                Some(a) if a.is_nan() => a,
                Some(_) if v.is_nan() => v,
                Some(a) => f(a, v),
            });
        }
        *x = acc.unwrap_or(*x);
    }
}

/// One process: rank 0 of 1.
#[derive(Clone, Copy, Debug, Default)]
pub struct Alone;

impl Comm for Alone {
    fn rank(&self) -> usize {
        0
    }
    fn size(&self) -> usize {
        1
    }
    fn allgather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        vec![bytes]
    }
    fn alltoall(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), 1, "alltoall of one rank takes one buffer");
        send
    }
}

/// The shared mailbox of the virtual ranks: `slot[from][to]`.
struct Mailbox {
    slot: Mutex<Vec<Vec<Option<Vec<u8>>>>>,
    barrier: Barrier,
}

/// Ranks on threads of one process ([`VirtualWorld::ranks`] gives one [`VirtualRank`] per
/// thread to start). A collective posts its buffers, waits for every rank, takes what was sent
/// to it and waits again (so the mailbox is free for the next collective).
pub struct VirtualWorld;

impl VirtualWorld {
    /// The communicators of `n` virtual ranks (give each to its own thread).
    pub fn ranks(n: usize) -> Vec<VirtualRank> {
        assert!(n >= 1);
        let mb = Arc::new(Mailbox {
            slot: Mutex::new(vec![vec![None; n]; n]),
            barrier: Barrier::new(n),
        });
        (0..n)
            .map(|rank| VirtualRank {
                rank,
                size: n,
                mb: mb.clone(),
            })
            .collect()
    }
}

/// One rank of a [`VirtualWorld`].
pub struct VirtualRank {
    rank: usize,
    size: usize,
    mb: Arc<Mailbox>,
}

impl Comm for VirtualRank {
    fn rank(&self) -> usize {
        self.rank
    }
    fn size(&self) -> usize {
        self.size
    }
    fn allgather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
        self.alltoall(vec![bytes; self.size])
    }
    fn alltoall(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
        assert_eq!(send.len(), self.size, "alltoall takes one buffer per rank");
        {
            let mut s = self.mb.slot.lock().expect("mailbox");
            for (q, b) in send.into_iter().enumerate() {
                s[self.rank][q] = Some(b);
            }
        }
        self.mb.barrier.wait();
        let got = {
            let mut s = self.mb.slot.lock().expect("mailbox");
            (0..self.size)
                .map(|q| s[q][self.rank].take().expect("every rank posts"))
                .collect()
        };
        self.mb.barrier.wait();
        got
    }
}

static ALONE: Alone = Alone;

/// Where the reductions of a pass run: over the first `owned` entries of the local arrays (the
/// rest is the halo of a distributed run), combined over the ranks of `comm`.
#[derive(Clone, Copy)]
pub struct Scope<'a> {
    /// The number of owned particles: the first entries of the local arrays.
    pub owned: usize,
    /// The communicator the reductions combine over.
    pub comm: &'a dyn Comm,
    /// The prefixes of the local arrays by halo depth (`crate::dist::Domain`'s; empty: every
    /// particle is a target of every pass).
    pub depths: &'a [usize],
    /// A shallow halo's links (None: one process, or a deep halo that a step never refreshes
    /// inside): the passes then compute the owned particles only and [`Scope::sync`] copies the
    /// owners' values into the halo between them.
    pub halo: Option<&'a HaloLinks>,
    /// The periodic copies of one process (docs/physics.md §13; None without a periodic axis):
    /// the local arrays hold them after the owned particles, the passes compute the owned
    /// particles only and [`Scope::sync_each`] gives the copies their originals' values.
    pub copies: Option<&'a Copies>,
}

/// Which owned particles a rank sends to each other rank's halo, and where the halo particles it
/// receives go (local indices): the links of a halo exchange.
#[derive(Debug, Default)]
pub struct HaloLinks {
    /// The owned particles (local indices) each rank holds in its halo, in its halo order.
    pub send: Vec<Vec<u32>>,
    /// The number of halo particles from each rank (in the order they arrive: by rank, each
    /// rank's in its `send` order).
    pub recv: Vec<usize>,
    /// The local index of the k-th particle received.
    pub slot: Vec<u32>,
    bytes: std::sync::atomic::AtomicU64,
    nanos: std::sync::atomic::AtomicU64,
}

impl HaloLinks {
    /// Links for `ranks` ranks that send and receive nothing.
    pub fn new(ranks: usize) -> Self {
        HaloLinks {
            send: vec![Vec::new(); ranks],
            recv: vec![0; ranks],
            ..Default::default()
        }
    }

    /// Send `write(i, w)` of every owned particle `i` that another rank holds in its halo and
    /// apply `read(j, r)` to every halo particle `j` with what its owner sent (collective).
    pub fn exchange(
        &self,
        comm: &dyn Comm,
        write: impl Fn(usize, &mut Writer),
        mut read: impl FnMut(usize, &mut Reader<'_>),
    ) {
        use std::sync::atomic::Ordering::Relaxed;
        let t0 = std::time::Instant::now();
        let out: Vec<Vec<u8>> = self
            .send
            .iter()
            .map(|idx| {
                let mut w = Writer::default();
                for &i in idx {
                    write(i as usize, &mut w);
                }
                w.0
            })
            .collect();
        let me = comm.rank();
        let sent: usize = (out.iter().enumerate())
            .filter(|(q, _)| *q != me)
            .map(|(_, b)| b.len())
            .sum();
        self.bytes.fetch_add(sent as u64, Relaxed);
        let got = comm.alltoall(out);
        let mut slots = self.slot.iter();
        for (q, b) in got.iter().enumerate() {
            let mut r = Reader::new(b);
            for _ in 0..self.recv[q] {
                let j = *slots.next().expect("one slot per halo particle") as usize;
                read(j, &mut r);
            }
        }
        self.nanos
            .fetch_add(t0.elapsed().as_nanos() as u64, Relaxed);
    }

    /// [`Self::exchange`] of the positions, velocities and densities (the local particles from
    /// `owned` on are the halo): one all-to-all.
    pub fn exchange_state<const D: usize>(
        &self,
        comm: &dyn Comm,
        owned: usize,
        (pos, vel, rho): (&mut [Vector<D>], &mut [Vector<D>], &mut [f64]),
    ) {
        let o = owned.min(pos.len());
        let (pos, hpos) = pos.split_at_mut(o);
        let (vel, hvel) = vel.split_at_mut(o);
        let (rho, hrho) = rho.split_at_mut(o);
        let write = |i: usize, w: &mut Writer| {
            (0..D).for_each(|k| w.f64(pos[i][k]));
            (0..D).for_each(|k| w.f64(vel[i][k]));
            w.f64(rho[i]);
        };
        self.exchange(comm, write, |j, r| {
            (0..D).for_each(|k| hpos[j - o][k] = r.f64());
            (0..D).for_each(|k| hvel[j - o][k] = r.f64());
            hrho[j - o] = r.f64();
        });
    }

    /// Bytes sent to other ranks by the exchanges so far.
    pub fn bytes(&self) -> u64 {
        self.bytes.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// Seconds spent in the exchanges so far (waits for the slower ranks included).
    pub fn seconds(&self) -> f64 {
        self.nanos.load(std::sync::atomic::Ordering::Relaxed) as f64 * 1e-9
    }
}

impl Scope<'static> {
    /// One process owning all `n` particles.
    pub fn alone(n: usize) -> Self {
        Scope {
            owned: n,
            comm: &ALONE,
            depths: &[],
            halo: None,
            copies: None,
        }
    }
}

impl<'a> Scope<'a> {
    /// One process owning `copies.owned` particles, with the periodic `copies` after them.
    pub fn with_copies(copies: &'a Copies) -> Self {
        Scope {
            owned: copies.owned,
            comm: &ALONE,
            depths: &[],
            halo: None,
            copies: Some(copies),
        }
    }
}

impl Scope<'_> {
    /// The targets of a pass with `later` passes after it in the time step, out of the `n`
    /// local particles: a prefix of the local arrays. The last pass needs the owned particles'
    /// rates only; each earlier pass those of the particles one support further out, so a pass
    /// with `later` passes after it computes the halo within `later + 1` cell rows (a cell row
    /// is a support plus the skin: one row of slack for the particles' motion since the
    /// re-sort). One process: all `n`.
    pub fn targets(&self, later: usize, n: usize) -> usize {
        if self.halo.is_some() || self.copies.is_some() {
            return self.owned.min(n);
        }
        self.depths.get(later).map_or(n, |&m| m.min(n))
    }

    /// With a shallow halo, copy each halo particle's values from its owner (collective):
    /// `write(i, w)` for the owned particles sent, `read(j, r)` for the halo particles received.
    /// Otherwise nothing.
    pub fn sync(
        &self,
        write: impl Fn(usize, &mut Writer),
        read: impl FnMut(usize, &mut Reader<'_>),
    ) {
        if let Some(h) = self.halo {
            h.exchange(self.comm, write, read);
        }
    }

    /// [`Self::sync`] of the entries of `v` (the halo's from index `owned` on): `write` the
    /// owned entries sent, `read` into the halo entries received. Periodic copies take their
    /// originals' values as they are (a position needs its shift: [`Self::shift_copies`]).
    pub fn sync_each<T: Copy + Send + Sync>(
        &self,
        v: &mut [T],
        write: impl Fn(&T, &mut Writer),
        read: impl Fn(&mut T, &mut Reader<'_>),
    ) {
        if let Some(c) = self.copies {
            c.sync(v, |_, _| {});
        }
        if self.halo.is_none() {
            return;
        }
        let o = self.owned.min(v.len());
        let (mine, halo) = v.split_at_mut(o);
        self.sync(|i, w| write(&mine[i], w), |j, r| read(&mut halo[j - o], r));
    }

    /// Give the periodic copies among the entries of `v` their originals' values, then
    /// `shift(entry, by)` with each copy's shift (padded to 3 components). Nothing without
    /// periodic copies.
    pub fn shift_copies<T: Copy + Send + Sync>(
        &self,
        v: &mut [T],
        shift: impl Fn(&mut T, &[f64; 3]) + Sync,
    ) {
        if let Some(c) = self.copies {
            c.sync(v, shift);
        }
    }

    /// [`Self::sync`] of positions, velocities and densities in one exchange (periodic copies:
    /// their originals' state, the positions shifted).
    pub fn sync_state<const D: usize>(
        &self,
        state: (&mut [Vector<D>], &mut [Vector<D>], &mut [f64]),
    ) {
        if let Some(c) = self.copies {
            let (pos, vel, rho) = state;
            c.sync(pos, |x, by| (0..D).for_each(|k| x[k] += by[k]));
            c.sync(vel, |_, _| {});
            c.sync(rho, |_, _| {});
            return;
        }
        if let Some(h) = self.halo {
            h.exchange_state(self.comm, self.owned, state);
        }
    }
}

#[cfg(feature = "mpi")]
pub use self::mpi_backend::{MpiComm, mpi_world};

#[cfg(feature = "mpi")]
mod mpi_backend {
    use super::Comm;
    use mpi::Count;
    use mpi::datatype::{Partition, PartitionMut};
    use mpi::traits::*;

    /// The world communicator of an `mpirun` (MPI is finalized when it is dropped).
    pub struct MpiComm {
        world: mpi::topology::SimpleCommunicator,
        _universe: mpi::environment::Universe,
    }

    // SAFETY: the solver calls the collectives from the one thread that drives the run (never
    // from the worker threads), so the MPI handles are only used by one thread at a time, which
    // MPI_THREAD_FUNNELED-style use of the default initialization allows.
    unsafe impl Send for MpiComm {}
    unsafe impl Sync for MpiComm {}

    /// Initialize MPI and return the world communicator (None if MPI was initialized already).
    pub fn mpi_world() -> Option<MpiComm> {
        let universe = mpi::initialize()?;
        Some(MpiComm {
            world: universe.world(),
            _universe: universe,
        })
    }

    fn displs(counts: &[Count]) -> Vec<Count> {
        counts
            .iter()
            .scan(0, |a, &c| {
                let d = *a;
                *a += c;
                Some(d)
            })
            .collect()
    }

    /// The buffers of `buf` (each with its leading pad byte dropped).
    fn split(buf: &[u8], counts: &[Count]) -> Vec<Vec<u8>> {
        let mut at = 0usize;
        counts
            .iter()
            .map(|&c| {
                let v = buf[at + 1..at + c as usize].to_vec();
                at += c as usize;
                v
            })
            .collect()
    }

    /// `b` behind one pad byte: Open MPI refuses (MPI_ERR_ARG) the dangling pointer of an
    /// empty Rust buffer, so no buffer on the wire is empty.
    fn padded(b: &[u8]) -> Vec<u8> {
        let mut v = Vec::with_capacity(b.len() + 1);
        v.push(0);
        v.extend_from_slice(b);
        v
    }

    impl Comm for MpiComm {
        fn rank(&self) -> usize {
            self.world.rank() as usize
        }
        fn size(&self) -> usize {
            self.world.size() as usize
        }
        fn allgather(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
            let bytes = padded(&bytes);
            let n = self.size();
            let mut counts = vec![0 as Count; n];
            self.world
                .all_gather_into(&(bytes.len() as Count), &mut counts[..]);
            let total: usize = counts.iter().map(|&c| c as usize).sum();
            let mut buf = vec![0u8; total];
            {
                let d = displs(&counts);
                let mut part = PartitionMut::new(&mut buf[..], counts.clone(), &d[..]);
                self.world.all_gather_varcount_into(&bytes[..], &mut part);
            }
            split(&buf, &counts)
        }
        fn allgather_fixed(&self, bytes: Vec<u8>) -> Vec<Vec<u8>> {
            let bytes = padded(&bytes);
            let mut buf = vec![0u8; bytes.len() * self.size()];
            self.world.all_gather_into(&bytes[..], &mut buf[..]);
            let counts = vec![bytes.len() as Count; self.size()];
            split(&buf, &counts)
        }
        fn alltoall(&self, send: Vec<Vec<u8>>) -> Vec<Vec<u8>> {
            let n = self.size();
            assert_eq!(send.len(), n, "alltoall takes one buffer per rank");
            let send: Vec<Vec<u8>> = send.iter().map(|b| padded(b)).collect();
            let scounts: Vec<Count> = send.iter().map(|b| b.len() as Count).collect();
            let mut rcounts = vec![0 as Count; n];
            self.world.all_to_all_into(&scounts[..], &mut rcounts[..]);
            let flat: Vec<u8> = send.concat();
            let total: usize = rcounts.iter().map(|&c| c as usize).sum();
            let mut buf = vec![0u8; total];
            {
                let (sd, rd) = (displs(&scounts), displs(&rcounts));
                let part = Partition::new(&flat[..], scounts.clone(), &sd[..]);
                let mut rpart = PartitionMut::new(&mut buf[..], rcounts.clone(), &rd[..]);
                self.world.all_to_all_varcount_into(&part, &mut rpart);
            }
            split(&buf, &rcounts)
        }
    }
}

/// The rank count of the `mpirun` (or other MPI launcher) this process was started by, from
/// the launcher's environment (Open MPI, MPICH/PMI, Slurm), if any.
pub fn launcher_ranks() -> Option<usize> {
    [
        "OMPI_COMM_WORLD_SIZE",
        "PMI_SIZE",
        "PMIX_SIZE",
        "MPI_LOCALNRANKS",
    ]
    .iter()
    .find_map(|k| std::env::var(k).ok()?.parse().ok())
}

/// This process's rank in the launcher's environment (0 outside a launcher).
pub fn launcher_rank() -> usize {
    ["OMPI_COMM_WORLD_RANK", "PMI_RANK", "PMIX_RANK"]
        .iter()
        .find_map(|k| std::env::var(k).ok()?.parse().ok())
        .unwrap_or(0)
}

/// Little-endian writer of the messages.
#[derive(Default)]
pub struct Writer(pub Vec<u8>);

impl Writer {
    /// Append `x`'s 8 bytes.
    pub fn f64(&mut self, x: f64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// Append `x`'s 8 bytes.
    pub fn u64(&mut self, x: u64) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
    /// Append `x`'s 4 bytes.
    pub fn u32(&mut self, x: u32) {
        self.0.extend_from_slice(&x.to_le_bytes());
    }
}

/// Little-endian reader of the messages.
pub struct Reader<'a> {
    b: &'a [u8],
    at: usize,
}

impl<'a> Reader<'a> {
    /// A reader at the start of `b`.
    pub fn new(b: &'a [u8]) -> Self {
        Self { b, at: 0 }
    }
    /// A reader at byte `at` of `b`.
    pub fn at(b: &'a [u8], at: usize) -> Self {
        Self { b, at }
    }
    /// True once every byte has been read.
    pub fn done(&self) -> bool {
        self.at >= self.b.len()
    }
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let v: [u8; N] = self.b[self.at..self.at + N]
            .try_into()
            .expect("message length");
        self.at += N;
        v
    }
    /// Read the next 8 bytes as an `f64` (panics past the end of the message).
    pub fn f64(&mut self) -> f64 {
        f64::from_le_bytes(self.take())
    }
    /// Read the next 8 bytes as an `i64` (panics past the end of the message).
    pub fn i64(&mut self) -> i64 {
        i64::from_le_bytes(self.take())
    }
    /// Read the next 8 bytes as a `u64` (panics past the end of the message).
    pub fn u64(&mut self) -> u64 {
        u64::from_le_bytes(self.take())
    }
    /// Read the next 4 bytes as a `u32` (panics past the end of the message).
    pub fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn virtual_ranks_exchange_and_reduce() {
        let ranks = VirtualWorld::ranks(3);
        let out: Vec<_> = std::thread::scope(|s| {
            let hs: Vec<_> = ranks
                .iter()
                .map(|c| {
                    s.spawn(move || {
                        let r = c.rank();
                        // alltoall: rank r sends [r, q] to q
                        let got = c.alltoall((0..3).map(|q| vec![r as u8, q as u8]).collect());
                        for (q, b) in got.iter().enumerate() {
                            assert_eq!(b, &vec![q as u8, r as u8]);
                        }
                        let mut sums = vec![ExactSum::new(), ExactSum::new()];
                        sums[0].add(1e100 * (r as f64 - 1.0));
                        sums[0].add(r as f64);
                        sums[1].add(0.1);
                        c.sum_exact(&mut sums);
                        let mut m = [r as f64, -(r as f64)];
                        c.max(&mut m);
                        let mut n = [r as f64];
                        c.min(&mut n);
                        let mut k = [r as u64 + 1];
                        c.sum_u64(&mut k);
                        // the merged collective: the same sums and maxima as the two apart
                        let mut both = [ExactSum::new()];
                        both[0].add(1e100 * (r as f64 - 1.0));
                        both[0].add(r as f64);
                        let mut bm = [-(r as f64), if r == 1 { f64::NAN } else { 0.0 }];
                        c.sum_exact_max(&mut both, &mut bm);
                        assert_eq!(both[0].value(), 3.0);
                        assert_eq!(bm[0], 0.0);
                        assert!(bm[1].is_nan(), "a NaN on any rank is seen");
                        (
                            sums[0].value(),
                            sums[1].value(),
                            m,
                            n[0],
                            k[0],
                            c.any(r == 2),
                        )
                    })
                })
                .collect();
            hs.into_iter().map(|h| h.join().unwrap()).collect()
        });
        let exact_03: ExactSum = [0.1, 0.1, 0.1].into_iter().collect();
        for o in out {
            assert_eq!(o.0, 3.0);
            assert_eq!(o.1, exact_03.value());
            assert_eq!(o.2, [2.0, 0.0]);
            assert_eq!(o.3, 0.0);
            assert_eq!(o.4, 6);
            assert!(o.5);
        }
    }
}
