//! The tail of the candidate arrays: particles that are neighbours of the owned fluid particles
//! without being integrated. Today the wall images ([`crate::walls`]); the same layout will take
//! the halo of a distributed run and fixed ghost particles.
//!
//! Every pass gathers over the owned targets: first over the fluid candidates (the neighbour
//! list), then over the tail candidates (the tail's own list, built here), into separate
//! accumulators: that is where the wall part of the rates, and so P_s and P̂_s, come from.
//!
//! The images are rebuilt from the packed state before every pass, with an exact list (no
//! skin): an image k = S(j) is within the support of target i only if j is (for points on the
//! fluid side of axis-aligned walls, |r_i − S r_j| ≥ |r_i − r_j|), so the candidates of i's
//! images are the images of i itself and of its fluid neighbours. Everything is built in
//! particle order over fixed chunks: the same tail and the same lists for any thread count.

use super::lanes::Rec;
use crate::math::{Real, Vector};
use crate::neighbors::NeighborList;
use crate::walls::{ImageParams, Walls};
use rayon::prelude::*;

/// Particles per task of the tail builds.
const CHUNK: usize = 512;
/// One chunk's images (parent, wall set) and its targets near a wall.
type ChunkImages = (Vec<(u32, u32)>, Vec<u32>);

/// Below this many images their records are written in one task.
const SEQUENTIAL: usize = 8192;

/// The filled tail and its neighbour list (targets = the owned fluid particles).
#[derive(Clone, Debug, Default)]
pub struct Tail<const D: usize> {
    /// The packed records of the images (the same layout as the fluid's).
    pub(crate) recs: Vec<Rec<D>>,
    /// m_k = ρ_k V_k (the standard form's masses).
    pub(crate) mass: Vec<Real>,
    /// The viscous velocities u_k^ν (empty unless some wall is no-slip).
    pub(crate) u_visc: Vec<[Real; D]>,
    /// The fluid particle each image mirrors, and the set of walls (bit mask).
    pub(crate) parent: Vec<u32>,
    pub(crate) set: Vec<u32>,
    /// The images of fluid particle j are `first[j]..first[j + 1]`.
    first: Vec<u32>,
    /// The tail candidates of target i are `list[offsets[i]..offsets[i + 1]]`.
    offsets: Vec<u32>,
    list: Vec<u32>,
}

impl<const D: usize> Tail<D> {
    /// Number of tail particles.
    pub fn len(&self) -> usize {
        self.recs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.recs.is_empty()
    }

    /// The tail candidates of target i (empty if the tail was not built for it).
    #[inline(always)]
    pub fn of(&self, i: usize) -> &[u32] {
        match (self.offsets.get(i), self.offsets.get(i + 1)) {
            (Some(&a), Some(&b)) => &self.list[a as usize..b as usize],
            _ => &[],
        }
    }

    /// Number of (target, tail candidate) pairs in the list.
    pub fn pairs(&self) -> usize {
        self.list.len()
    }

    /// The parent and the wall set of each image.
    pub fn images(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.parent.iter().copied().zip(self.set.iter().copied())
    }

    /// Positions of the images (for tests and diagnostics).
    pub fn positions(&self) -> Vec<Vector<D>> {
        self.recs.iter().map(|r| Vector(r.x)).collect()
    }

    pub fn heap_bytes(&self) -> usize {
        self.recs.capacity() * std::mem::size_of::<Rec<D>>()
            + (self.mass.capacity()) * 8
            + self.u_visc.capacity() * 8 * D
            + (self.parent.capacity()
                + self.set.capacity()
                + self.first.capacity()
                + self.offsets.capacity()
                + self.list.capacity())
                * 4
    }

    /// Build the images of `pack` through `walls` and the tail list of every target. Two
    /// parallel sweeps (each a fixed chunking, concatenated in order): the images and the
    /// targets near a wall, then the lists of those targets only.
    pub(crate) fn fill(
        &mut self,
        walls: &Walls,
        prm: ImageParams<D>,
        pack: &[Rec<D>],
        nb: &NeighborList<D>,
    ) {
        let n = pack.len();
        // 1. which images (parent, set) in particle order then set order, and which targets
        // are closer to a wall than the support (only they can see an image)
        let chunks: Vec<ChunkImages> = pack
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(c, recs)| {
                let (mut v, mut near_targets) = (Vec::new(), Vec::new());
                for (m, r) in recs.iter().enumerate() {
                    let near = walls.near(&r.x, prm.support);
                    if near != 0 {
                        let i = (c * CHUNK + m) as u32;
                        near_targets.push(i);
                        walls.for_each_set(near, |s| v.push((i, s)));
                    }
                }
                (v, near_targets)
            })
            .collect();
        self.parent.clear();
        self.set.clear();
        let mut targets = Vec::new();
        for (v, t) in &chunks {
            for &(p, s) in v {
                self.parent.push(p);
                self.set.push(s);
            }
            targets.extend_from_slice(t);
        }
        self.first.clear();
        self.first.resize(n + 1, 0);
        for &p in &self.parent {
            self.first[p as usize + 1] += 1;
        }
        for j in 0..n {
            self.first[j + 1] += self.first[j];
        }
        // 2. their records
        self.write_records(walls, prm, pack);
        // 3. the lists of the targets near a wall: the images of the target itself and of its
        // fluid neighbours inside the support
        let s2 = prm.support * prm.support;
        let (recs, first) = (&self.recs, &self.first);
        let lists: Vec<(Vec<u32>, Vec<u32>)> = targets
            .par_chunks(CHUNK / 8)
            .map(|ts| {
                let (mut counts, mut list) = (Vec::with_capacity(ts.len()), Vec::new());
                for &i in ts {
                    let i = i as usize;
                    let start = list.len();
                    let xi = Vector(pack[i].x);
                    let mut visit = |j: usize| {
                        for k in first[j]..first[j + 1] {
                            if (Vector(recs[k as usize].x) - xi).norm2() < s2 {
                                list.push(k);
                            }
                        }
                    };
                    visit(i);
                    for j in nb.of(i) {
                        visit(j as usize);
                    }
                    counts.push((list.len() - start) as u32);
                }
                (counts, list)
            })
            .collect();
        // offsets over all targets (those far from every wall have empty lists)
        self.offsets.clear();
        self.offsets.resize(n + 1, 0);
        self.list.clear();
        let mut t = targets.iter();
        for (counts, list) in &lists {
            for &c in counts {
                let i = *t.next().expect("one count per target") as usize;
                self.offsets[i + 1] = c;
            }
            self.list.extend_from_slice(list);
        }
        for i in 0..n {
            self.offsets[i + 1] += self.offsets[i];
        }
    }

    /// (Re)write the image records from their parents' records (positions, velocities,
    /// densities and, where the records hold them, the halved density gradients).
    pub(crate) fn write_records(&mut self, walls: &Walls, prm: ImageParams<D>, pack: &[Rec<D>]) {
        let m = self.parent.len();
        self.recs.resize(m, Rec::default());
        self.mass.resize(m, 0.0);
        let no_slip = walls.any_no_slip();
        self.u_visc.resize(if no_slip { m } else { 0 }, [0.0; D]);
        let (parent, set) = (&self.parent, &self.set);
        let uv = &mut self.u_visc;
        let fill = |k: usize, r: &mut Rec<D>, mk: &mut Real| -> [Real; D] {
            let p = &pack[parent[k] as usize];
            let grad = Vector(p.gh) * 2.0;
            let im = walls.image(set[k], Vector(p.x), Vector(p.u), grad, &prm);
            r.x = im.x.0;
            r.u = im.u.0;
            r.dr = p.dr + im.drho;
            r.v = p.v;
            r.gh = (im.grad * 0.5).0;
            *mk = (r.dr + prm.rho0) * r.v;
            im.u_visc.0
        };
        if m < SEQUENTIAL {
            // a few thousand images: one task (a parallel loop would cost more in wake-ups)
            for k in 0..m {
                let u = fill(k, &mut self.recs[k], &mut self.mass[k]);
                if no_slip {
                    uv[k] = u;
                }
            }
        } else if no_slip {
            self.recs
                .par_chunks_mut(CHUNK)
                .zip(self.mass.par_chunks_mut(CHUNK))
                .zip(uv.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, ((rs, ms), us))| {
                    for q in 0..rs.len() {
                        us[q] = fill(c * CHUNK + q, &mut rs[q], &mut ms[q]);
                    }
                });
        } else {
            self.recs
                .par_chunks_mut(CHUNK)
                .zip(self.mass.par_chunks_mut(CHUNK))
                .enumerate()
                .for_each(|(c, (rs, ms))| {
                    for q in 0..rs.len() {
                        fill(c * CHUNK + q, &mut rs[q], &mut ms[q]);
                    }
                });
        }
    }

    /// Drop every image (a run without walls).
    pub(crate) fn clear(&mut self) {
        self.recs.clear();
        self.mass.clear();
        self.u_visc.clear();
        self.parent.clear();
        self.set.clear();
        self.first.clear();
        self.offsets.clear();
        self.list.clear();
    }
}
