//! Checkpoints: the exact state of a run, to resume it bit for bit.
//!
//! Binary, little-endian: the magic `DSPHCKPT`, a format version (u32), the payload length (u64),
//! the payload, and the FNV-1a 64-bit hash of the payload. Files are written atomically
//! (temporary file, fsync, rename), so a run killed while writing keeps the previous checkpoint.
//! A file with a wrong magic, version, length or hash is refused, never loaded.

use crate::energy::ENTRIES;
use crate::io::write_atomic_with;
use crate::math::Vector;
use crate::neighbors::BuildPositions;
use crate::particles::Particles;
pub use crate::sim::RunStats;
use std::path::Path;

const MAGIC: &[u8; 8] = b"DSPHCKPT";
/// Version 4 stores the dimension (2 or 3); version 5 the number of heats and the particles'
/// periodic crossing counts; versions 3 (2D only) and 4 are still read.
const VERSION: u32 = 5;

/// Why a checkpoint file cannot be resumed from.
#[derive(Debug, thiserror::Error)]
pub enum CheckpointError {
    #[error("cannot read {}: {source}", path.display())]
    Read {
        path: std::path::PathBuf,
        source: std::io::Error,
    },
    /// Not a complete, intact checkpoint of a version this build reads (`reason` says which).
    #[error("refusing checkpoint {}: {reason}", path.display())]
    Refused {
        path: std::path::PathBuf,
        reason: String,
    },
}

/// Everything a resumed run needs to continue exactly as if it had never stopped.
#[derive(Clone, Debug, PartialEq)]
pub struct Checkpoint {
    /// The resolved configuration (TOML) of the run.
    pub config_toml: String,
    pub t: f64,
    pub step: u64,
    pub last_dt: f64,
    /// The heats at the checkpoint, in the order of the ledger's entries
    /// ([`crate::energy::LEDGER`]).
    pub heats: [f64; ENTRIES],
    /// The run's counters (the wall reflections since format version 2).
    pub stats: RunStats,
    /// The particles, in any dimension.
    pub particles: StoredParticles,
    pub run: RunTotals,
    /// energy.csv and probes.csv at the checkpoint (the files are cut there on resume).
    pub energy: Table,
    pub probes: Table,
    /// Snapshot times written so far.
    pub snapshots: Vec<f64>,
    /// The probe's internal state (case-specific numbers).
    pub probe: Vec<f64>,
    /// The positions (x0, y0[, z0], x1, …, in particle order) the neighbour list in use was built
    /// from, so that a resumed run rebuilds the very same list and continues bit for bit from
    /// any state, not only from one where the list was fresh (format version 3). Empty: build
    /// a fresh list at the saved state.
    pub list_positions: Vec<f64>,
}

/// Run-level numbers at the checkpoint.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct RunTotals {
    /// E_m and E_C of the initial state.
    pub e_m0: f64,
    pub e_c0: f64,
    /// E_tot of the first energy row (None before it is written; NaN on disk).
    pub e_tot0: Option<f64>,
    /// Wall seconds of the run so far.
    pub wall_s: f64,
    /// The simulated time of the next checkpoint.
    pub next_checkpoint: f64,
}

/// A CSV table at the checkpoint: its length in bytes and the FNV-1a hash of those bytes (a
/// resume cuts the file there and refuses a file that is not the one this checkpoint's run
/// wrote: another run's files in the same directory, an edited file).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct Table {
    pub bytes: u64,
    pub hash: u64,
}

/// Particles of either dimension, as stored: `dim` components per particle in `pos` and `vel`.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct StoredParticles {
    pub dim: usize,
    pub pos: Vec<f64>,
    pub vel: Vec<f64>,
    pub rho: Vec<f64>,
    pub mass: Vec<f64>,
    pub id: Vec<u32>,
    /// The periodic crossing counts, `dim` per particle (empty without a periodic axis).
    pub wrap: Vec<i32>,
}

impl StoredParticles {
    pub fn from_particles<const D: usize>(p: &Particles<D>) -> Self {
        Self {
            dim: D,
            pos: p.pos.iter().flat_map(|x| x.0).collect(),
            vel: p.vel.iter().flat_map(|x| x.0).collect(),
            rho: p.rho.clone(),
            mass: p.mass.clone(),
            id: p.id.clone(),
            wrap: p.wrap.iter().flat_map(|n| *n).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.rho.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rho.is_empty()
    }

    /// The particles in `D` dimensions (an error if they were stored in another).
    pub fn to_particles<const D: usize>(&self) -> Result<Particles<D>, String> {
        if self.dim != D {
            return Err(format!(
                "the checkpoint holds {}D particles, the case is {D}D",
                self.dim
            ));
        }
        let vectors = |v: &[f64]| -> Vec<Vector<D>> {
            v.chunks_exact(D)
                .map(|c| Vector(std::array::from_fn(|k| c[k])))
                .collect()
        };
        Ok(Particles {
            pos: vectors(&self.pos),
            vel: vectors(&self.vel),
            rho: self.rho.clone(),
            mass: self.mass.clone(),
            id: self.id.clone(),
            wrap: self
                .wrap
                .chunks_exact(D)
                .map(|c| std::array::from_fn(|k| c[k]))
                .collect(),
        })
    }
}

/// FNV-1a 64 of `bytes`.
pub fn fnv1a(bytes: &[u8]) -> u64 {
    fnv1a_extend(FNV_OFFSET, bytes)
}

/// The FNV-1a 64 offset basis (the hash of no bytes).
pub const FNV_OFFSET: u64 = 0xcbf29ce484222325;

/// Continue an FNV-1a 64 hash `h` over `bytes`.
pub fn fnv1a_extend(mut h: u64, bytes: &[u8]) -> u64 {
    for &b in bytes {
        h ^= b as u64;
        h = h.wrapping_mul(0x100000001b3);
    }
    h
}

/// Where the payload goes: a vector ([`Checkpoint::encode`]), a count and hash (the first of
/// the two passes of [`Checkpoint::write`]) or a file (the second).
pub trait Sink {
    fn put(&mut self, bytes: &[u8]);
}

impl Sink for Vec<u8> {
    fn put(&mut self, bytes: &[u8]) {
        self.extend_from_slice(bytes);
    }
}

/// The length and FNV-1a hash of what is put.
struct Measure {
    len: u64,
    hash: u64,
}

impl Sink for Measure {
    fn put(&mut self, bytes: &[u8]) {
        self.len += bytes.len() as u64;
        self.hash = fnv1a_extend(self.hash, bytes);
    }
}

/// A writer, keeping the first error.
struct Stream<T: std::io::Write> {
    w: T,
    err: Option<std::io::Error>,
}

impl<T: std::io::Write> Sink for Stream<T> {
    fn put(&mut self, bytes: &[u8]) {
        if self.err.is_none()
            && let Err(e) = self.w.write_all(bytes)
        {
            self.err = Some(e);
        }
    }
}

struct W<'s>(&'s mut dyn Sink);

impl W<'_> {
    fn u64(&mut self, v: u64) {
        self.0.put(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.put(&v.to_le_bytes());
    }
    fn f64s(&mut self, v: &[f64]) {
        self.u64(v.len() as u64);
        for &x in v {
            self.f64(x);
        }
    }
}

/// Writers of the two large parts of the payload, the particle block and the list's build
/// positions, from the run's own arrays ([`Checkpoint::write_state`]).
type Parts<'a> = (&'a dyn Fn(&mut W<'_>), &'a dyn Fn(&mut W<'_>));

/// The particle block: dimension, count, whether crossing counts follow (0 or 1), then per
/// particle position, velocity, ρ, m, id (and its D crossing counts).
fn put_particles<const D: usize>(w: &mut W<'_>, p: &Particles<D>) {
    w.u64(D as u64);
    w.u64(p.len() as u64);
    let wraps = p.wrap.len() == p.len() && !p.is_empty();
    w.u64(wraps as u64);
    for i in 0..p.len() {
        for k in 0..D {
            w.f64(p.pos[i][k]);
        }
        for k in 0..D {
            w.f64(p.vel[i][k]);
        }
        w.f64(p.rho[i]);
        w.f64(p.mass[i]);
        w.u64(p.id[i] as u64);
        if wraps {
            for k in 0..D {
                w.u64(p.wrap[i][k] as i64 as u64);
            }
        }
    }
}

struct R<'a> {
    b: &'a [u8],
    at: usize,
}

impl R<'_> {
    fn take(&mut self, n: usize) -> Result<&[u8], String> {
        if self.b.len() - self.at < n {
            return Err(format!("truncated payload at byte {}", self.at));
        }
        let s = &self.b[self.at..self.at + n];
        self.at += n;
        Ok(s)
    }
    fn u64(&mut self) -> Result<u64, String> {
        Ok(u64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn f64(&mut self) -> Result<f64, String> {
        Ok(f64::from_le_bytes(self.take(8)?.try_into().unwrap()))
    }
    fn len(&mut self, per_item: usize) -> Result<usize, String> {
        let n = self.u64()? as usize;
        if n.saturating_mul(per_item) > self.b.len() - self.at {
            return Err(format!("implausible length {n} at byte {}", self.at));
        }
        Ok(n)
    }
    fn f64s(&mut self) -> Result<Vec<f64>, String> {
        let n = self.len(8)?;
        (0..n).map(|_| self.f64()).collect()
    }
}

impl Checkpoint {
    pub fn encode(&self) -> Vec<u8> {
        let mut payload = Vec::new();
        self.payload(&mut payload, None);
        let mut out = Vec::with_capacity(payload.len() + 28);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&VERSION.to_le_bytes());
        out.extend_from_slice(&(payload.len() as u64).to_le_bytes());
        out.extend_from_slice(&payload);
        out.extend_from_slice(&fnv1a(&payload).to_le_bytes());
        out
    }

    /// The payload into `sink`, its particle block and list positions from `parts` where given
    /// (else from the checkpoint's own).
    fn payload(&self, sink: &mut dyn Sink, parts: Option<Parts<'_>>) {
        let mut w = W(sink);
        w.u64(self.config_toml.len() as u64);
        w.0.put(self.config_toml.as_bytes());
        w.f64(self.t);
        w.u64(self.step);
        w.f64(self.last_dt);
        w.u64(self.heats.len() as u64);
        for &q in &self.heats {
            w.f64(q);
        }
        let s = &self.stats;
        for x in [
            s.steps,
            s.particle_steps,
            s.pair_interactions,
            s.list_builds,
            s.mid_step_rebuilds,
            s.wall_reflections,
        ] {
            w.u64(x);
        }
        match parts {
            Some((particles, _)) => particles(&mut w),
            None => {
                let p = &self.particles;
                let d = p.dim;
                w.u64(d as u64);
                w.u64(p.len() as u64);
                let wraps = p.wrap.len() == d * p.len() && !p.is_empty();
                w.u64(wraps as u64);
                for i in 0..p.len() {
                    for k in 0..d {
                        w.f64(p.pos[d * i + k]);
                    }
                    for k in 0..d {
                        w.f64(p.vel[d * i + k]);
                    }
                    w.f64(p.rho[i]);
                    w.f64(p.mass[i]);
                    w.u64(p.id[i] as u64);
                    if wraps {
                        for k in 0..d {
                            w.u64(p.wrap[d * i + k] as i64 as u64);
                        }
                    }
                }
            }
        }
        let r = &self.run;
        for x in [
            r.e_m0,
            r.e_c0,
            r.e_tot0.unwrap_or(f64::NAN),
            r.wall_s,
            r.next_checkpoint,
        ] {
            w.f64(x);
        }
        // (on disk: both lengths, then both hashes)
        for x in [
            self.energy.bytes,
            self.probes.bytes,
            self.energy.hash,
            self.probes.hash,
        ] {
            w.u64(x);
        }
        w.f64s(&self.snapshots);
        w.f64s(&self.probe);
        match parts {
            Some((_, list_positions)) => list_positions(&mut w),
            None => w.f64s(&self.list_positions),
        }
    }

    /// Decode, refusing anything that is not a complete, intact checkpoint of this version.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        if bytes.len() < 28 || &bytes[..8] != MAGIC {
            return Err("not a deltasph checkpoint (bad magic or too short)".into());
        }
        let version = u32::from_le_bytes(bytes[8..12].try_into().unwrap());
        if !(3..=VERSION).contains(&version) {
            return Err(format!(
                "checkpoint format version {version}, this build reads 3 to {VERSION}"
            ));
        }
        let len = u64::from_le_bytes(bytes[12..20].try_into().unwrap()) as usize;
        if bytes.len() != 20 + len + 8 {
            return Err(format!(
                "truncated or padded: {} bytes, the header promises {}",
                bytes.len(),
                20 + len + 8
            ));
        }
        let payload = &bytes[20..20 + len];
        let sum = u64::from_le_bytes(bytes[20 + len..].try_into().unwrap());
        if fnv1a(payload) != sum {
            return Err("checksum mismatch: the file is corrupt".into());
        }
        let mut r = R { b: payload, at: 0 };
        let n = r.len(1)?;
        let config_toml = String::from_utf8(r.take(n)?.to_vec())
            .map_err(|_| "configuration is not UTF-8".to_string())?;
        let t = r.f64()?;
        let step = r.u64()?;
        let last_dt = r.f64()?;
        // (before version 5: the four heats of that ledger, Q_δ, Q_ν, Q_s, Q̂_s)
        let nh = if version >= 5 { r.len(8)? } else { 4 };
        if nh > ENTRIES {
            return Err(format!(
                "{nh} heats; this build's ledger has {ENTRIES} entries"
            ));
        }
        let mut heats = [0.0; ENTRIES];
        for q in &mut heats[..nh] {
            *q = r.f64()?;
        }
        let stats = RunStats {
            steps: r.u64()?,
            particle_steps: r.u64()?,
            pair_interactions: r.u64()?,
            list_builds: r.u64()?,
            mid_step_rebuilds: r.u64()?,
            wall_reflections: r.u64()?,
        };
        let dim = if version == 3 { 2 } else { r.u64()? as usize };
        if !(dim == 2 || dim == 3) {
            return Err(format!("dimension {dim} (allowed: 2, 3)"));
        }
        let np = r.len(8 * (2 * dim + 3))?;
        let wraps = version >= 5 && r.u64()? == 1;
        let mut particles = StoredParticles {
            dim,
            ..Default::default()
        };
        for _ in 0..np {
            for _ in 0..dim {
                particles.pos.push(r.f64()?);
            }
            for _ in 0..dim {
                particles.vel.push(r.f64()?);
            }
            let (rho, mass) = (r.f64()?, r.f64()?);
            let id = r.u64()?;
            particles.rho.push(rho);
            particles.mass.push(mass);
            particles
                .id
                .push(u32::try_from(id).map_err(|_| "bad particle id".to_string())?);
            if wraps {
                for _ in 0..dim {
                    let n = r.u64()? as i64;
                    particles.wrap.push(
                        i32::try_from(n).map_err(|_| "bad periodic crossing count".to_string())?,
                    );
                }
            }
        }
        let run = RunTotals {
            e_m0: r.f64()?,
            e_c0: r.f64()?,
            e_tot0: Some(r.f64()?).filter(|x| !x.is_nan()),
            wall_s: r.f64()?,
            next_checkpoint: r.f64()?,
        };
        let (energy_bytes, probes_bytes) = (r.u64()?, r.u64()?);
        let energy = Table {
            bytes: energy_bytes,
            hash: r.u64()?,
        };
        let probes = Table {
            bytes: probes_bytes,
            hash: r.u64()?,
        };
        let snapshots = r.f64s()?;
        let probe = r.f64s()?;
        let list_positions = r.f64s()?;
        if !list_positions.is_empty() && list_positions.len() != dim * np {
            return Err(format!(
                "{} list positions for {np} particles",
                list_positions.len()
            ));
        }
        if r.at != payload.len() {
            return Err("trailing bytes in the payload".into());
        }
        Ok(Self {
            config_toml,
            t,
            step,
            last_dt,
            heats,
            stats,
            particles,
            run,
            energy,
            probes,
            snapshots,
            probe,
            list_positions,
        })
    }

    pub fn write(&self, path: &Path) -> std::io::Result<()> {
        self.write_with(path, None)
    }

    /// [`Self::write`] with the particles and the list's build positions (in particle order)
    /// read from the run's arrays rather than from `self` (whose own are then ignored): the
    /// same file as a checkpoint holding copies of them, without the copies or the encoded
    /// file in memory (two passes over the state: its length and hash, then the file).
    pub fn write_state<const D: usize>(
        &self,
        path: &Path,
        particles: &Particles<D>,
        list_positions: &BuildPositions<'_, D>,
    ) -> std::io::Result<()> {
        let p = |w: &mut W<'_>| put_particles(w, particles);
        let l = |w: &mut W<'_>| {
            w.u64((D * list_positions.len()) as u64);
            for i in 0..list_positions.len() {
                let x = list_positions.get(i);
                for k in 0..D {
                    w.f64(x[k]);
                }
            }
        };
        self.write_with(path, Some((&p, &l)))
    }

    fn write_with(&self, path: &Path, parts: Option<Parts<'_>>) -> std::io::Result<()> {
        let mut m = Measure {
            len: 0,
            hash: FNV_OFFSET,
        };
        self.payload(&mut m, parts);
        write_atomic_with(path, |f| {
            let mut s = Stream {
                w: std::io::BufWriter::with_capacity(1 << 20, f),
                err: None,
            };
            s.put(MAGIC);
            s.put(&VERSION.to_le_bytes());
            s.put(&m.len.to_le_bytes());
            self.payload(&mut s, parts);
            s.put(&m.hash.to_le_bytes());
            if let Some(e) = s.err {
                return Err(e);
            }
            std::io::Write::flush(&mut s.w)
        })
    }

    pub fn read(path: &Path) -> Result<Self, CheckpointError> {
        let bytes = std::fs::read(path).map_err(|source| CheckpointError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::decode(&bytes).map_err(|reason| CheckpointError::Refused {
            path: path.to_path_buf(),
            reason,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample() -> Checkpoint {
        let mut p = Particles::default();
        p.push(Vector([0.1, -0.2]), Vector([1.0, 2.0]), 1.001, 0.01);
        p.push(Vector([-0.0, 1e-300]), Vector([f64::MAX, 3.0]), 0.999, 0.02);
        Checkpoint {
            config_toml: "case = \"oscillating_drop\"\n".into(),
            t: 1.25,
            step: 42,
            last_dt: 0.01,
            heats: std::array::from_fn(|k| if k == 0 { 1e-3 } else { 0.0 }),
            stats: RunStats {
                steps: 42,
                particle_steps: 84,
                pair_interactions: 1000,
                list_builds: 43,
                mid_step_rebuilds: 0,
                wall_reflections: 0,
            },
            particles: StoredParticles::from_particles(&p),
            run: RunTotals {
                e_m0: 1.5,
                e_c0: 2e-3,
                e_tot0: None,
                wall_s: 3.5,
                next_checkpoint: 2.0,
            },
            energy: Table {
                bytes: 1234,
                hash: 0xdead_beef,
            },
            probes: Table {
                bytes: 567,
                hash: 42,
            },
            snapshots: vec![0.5, 1.0],
            probe: vec![1.25, 0.3, 1.1, 0.001],
            list_positions: vec![0.1, -0.2, 0.0, 1e-300],
        }
    }

    /// Written from the run's arrays (two passes, streamed) or from the checkpoint's own
    /// copies: the same file, and it reads back.
    #[test]
    fn a_streamed_state_is_the_encoded_checkpoint() {
        let c = sample();
        let p = c.particles.to_particles::<2>().unwrap();
        let list: Vec<Vector<2>> = c
            .list_positions
            .chunks_exact(2)
            .map(|x| Vector([x[0], x[1]]))
            .collect();
        let dir = std::env::temp_dir().join(format!("deltasph-ckpt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("checkpoint.bin");
        let mut bare = c.clone();
        bare.particles = StoredParticles::default();
        bare.list_positions = Vec::new();
        bare.write_state(&path, &p, &BuildPositions::Owned(list))
            .unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(bytes, c.encode());
        assert_eq!(Checkpoint::read(&path).unwrap(), c);
        // and the plain write
        c.write(&path).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), c.encode());
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn round_trip_is_exact() {
        let c = sample();
        let d = Checkpoint::decode(&c.encode()).unwrap();
        assert_eq!(d.encode(), c.encode());
        assert_eq!(d.particles, c.particles);
        assert_eq!(
            d.particles.to_particles::<2>().unwrap().pos[1].0,
            [-0.0, 1e-300]
        );
        assert!(d.particles.to_particles::<3>().is_err());
        assert_eq!(d, c);
        assert_eq!(d.run.e_tot0, None);
        // the on-disk layout: both lengths, then both hashes, after the run totals (NaN: unset)
        let b = c.encode();
        let tail = 8 * (3 + c.snapshots.len() + c.probe.len() + c.list_positions.len());
        let at = b.len() - 8 - tail - 4 * 8;
        let words: Vec<u64> = (0..4)
            .map(|k| u64::from_le_bytes(b[at + 8 * k..at + 8 * k + 8].try_into().unwrap()))
            .collect();
        assert_eq!(words, [1234, 567, 0xdead_beef, 42]);
        let nan = f64::from_le_bytes(b[at - 24..at - 16].try_into().unwrap());
        assert!(nan.is_nan(), "E_tot0 unset is NaN on disk");
    }

    #[test]
    fn version_3_and_4_files_are_read() {
        // version 4 is version 5 without the number of heats (four of them, no W_s) and without
        // the crossing counts' flag; version 3 is version 4 without the dimension
        let c = sample();
        assert_eq!(c.heats[4], 0.0);
        let v5 = c.encode();
        let payload = &v5[20..v5.len() - 8];
        let h = 8 + c.config_toml.len() + 3 * 8;
        assert_eq!(&payload[h..h + 8], &(ENTRIES as u64).to_le_bytes());
        let heats = h + 8;
        let stats = heats + ENTRIES * 8;
        let dim = stats + 6 * 8;
        assert_eq!(&payload[dim..dim + 8], &2u64.to_le_bytes());
        let flag = dim + 16;
        assert_eq!(&payload[flag..flag + 8], &0u64.to_le_bytes());
        let file = |version: u32, p: &[u8]| {
            let mut v = Vec::new();
            v.extend_from_slice(MAGIC);
            v.extend_from_slice(&version.to_le_bytes());
            v.extend_from_slice(&(p.len() as u64).to_le_bytes());
            v.extend_from_slice(p);
            v.extend_from_slice(&fnv1a(p).to_le_bytes());
            v
        };
        let p4: Vec<u8> = [
            &payload[..h],
            &payload[heats..heats + 4 * 8],
            &payload[stats..flag],
            &payload[flag + 8..],
        ]
        .concat();
        let d = Checkpoint::decode(&file(4, &p4)).unwrap();
        assert_eq!(d.encode(), v5);
        let at = h + 4 * 8 + 6 * 8;
        let p3: Vec<u8> = [&p4[..at], &p4[at + 8..]].concat();
        let d = Checkpoint::decode(&file(3, &p3)).unwrap();
        assert_eq!(d.encode(), v5);
    }

    #[test]
    fn crossing_counts_round_trip() {
        let mut c = sample();
        let mut p = c.particles.to_particles::<2>().unwrap();
        p.wrap = vec![[3, -1]; p.len()];
        c.particles = StoredParticles::from_particles(&p);
        let d = Checkpoint::decode(&c.encode()).unwrap();
        assert_eq!(d.particles.to_particles::<2>().unwrap().wrap, p.wrap);
    }

    #[test]
    fn three_dimensions_round_trip() {
        let mut c = sample();
        let mut p = Particles::<3>::default();
        p.push(
            Vector([0.1, -0.2, 0.3]),
            Vector([1.0, 2.0, -3.0]),
            1.001,
            0.01,
        );
        p.push(
            Vector([-0.0, 1e-300, 5.0]),
            Vector([f64::MAX, 3.0, 0.0]),
            0.999,
            0.02,
        );
        c.particles = StoredParticles::from_particles(&p);
        c.list_positions = vec![0.0; 6];
        let d = Checkpoint::decode(&c.encode()).unwrap();
        assert_eq!(d.encode(), c.encode());
        assert_eq!(d.particles.to_particles::<3>().unwrap(), p);
        // 3D particles with a 2D list: refused
        c.list_positions = vec![0.0; 4];
        assert!(Checkpoint::decode(&c.encode()).is_err());
    }

    #[test]
    fn corrupt_or_truncated_is_refused() {
        let bytes = sample().encode();
        for cut in [0, 10, 27, bytes.len() / 2, bytes.len() - 1] {
            assert!(Checkpoint::decode(&bytes[..cut]).is_err(), "cut at {cut}");
        }
        for flip in [0, 9, 30, bytes.len() / 2, bytes.len() - 3] {
            let mut b = bytes.clone();
            b[flip] ^= 0x40;
            assert!(Checkpoint::decode(&b).is_err(), "flip at {flip}");
        }
        let mut longer = bytes.clone();
        longer.push(0);
        assert!(Checkpoint::decode(&longer).is_err());
    }
}
