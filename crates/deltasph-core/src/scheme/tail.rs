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

use super::passes::Consts;
use super::records::{Rec, write_standard_terms};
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
    /// The images of fluid particle j are `of_parent[j] = [first, count]` (dense over the
    /// particles, zero but for the parents: reset at each build through `parent`).
    of_parent: Vec<[u32; 2]>,
    /// The tail candidates of target i are `of_target[i] = [first, count]` of `list` (dense,
    /// zero but for the targets near a wall: reset at each build through `targets`).
    of_target: Vec<[u32; 2]>,
    targets: Vec<u32>,
    list: Vec<u32>,
    /// The particles within the support plus twice the list's largest displacement
    /// ([`NeighborList::max_displacement`]) of a wall at the first build for the fluid list
    /// `near_of` (its build id): while that list is in use no other particle comes within the
    /// support of a wall (each stays within that displacement of the list's build positions,
    /// as the positions of the first build do), so the builds look only at these.
    near: Vec<u32>,
    near_of: Option<u64>,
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
        match self.of_target.get(i) {
            Some(&[a, c]) => &self.list[a as usize..(a + c) as usize],
            None => &[],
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
            + (self.of_parent.capacity() + self.of_target.capacity()) * 8
            + (self.parent.capacity()
                + self.set.capacity()
                + self.targets.capacity()
                + self.list.capacity()
                + self.near.capacity())
                * 4
    }

    /// Build the images of `pack` through `walls` and the tail list of every target. Two
    /// parallel sweeps (each a fixed chunking, concatenated in order) over the particles that
    /// can be near a wall while `nb` is in use: the images and the targets near a wall, then
    /// the lists of those targets only.
    pub(crate) fn fill(
        &mut self,
        walls: &Walls,
        prm: ImageParams<D>,
        pack: &[Rec<D>],
        nb: &NeighborList<D>,
    ) {
        let n = pack.len();
        // 0. the particles that may come near a wall with this fluid list (once per list)
        if self.near_of != Some(nb.build_id()) || self.of_parent.len() != n {
            let reach = prm.support + 2.0 * nb.max_displacement();
            let chunks: Vec<Vec<u32>> = pack
                .par_chunks(CHUNK)
                .enumerate()
                .map(|(c, recs)| {
                    (0..recs.len())
                        .filter(|&m| walls.near(&recs[m].x, reach) != 0)
                        .map(|m| (c * CHUNK + m) as u32)
                        .collect()
                })
                .collect();
            self.near = chunks.concat();
            self.near_of = Some(nb.build_id());
        }
        if self.of_parent.len() != n {
            self.of_parent.clear();
            self.of_parent.resize(n, [0, 0]);
            self.of_target.clear();
            self.of_target.resize(n, [0, 0]);
        } else {
            for &p in &self.parent {
                self.of_parent[p as usize] = [0, 0];
            }
            for &t in &self.targets {
                self.of_target[t as usize] = [0, 0];
            }
        }
        // 1. which images (parent, set) in particle order then set order, and which targets
        // are closer to a wall than the support (only they can see an image)
        let chunks: Vec<ChunkImages> = self
            .near
            .par_chunks(CHUNK)
            .map(|idx| {
                let (mut v, mut near_targets) = (Vec::new(), Vec::new());
                for &i in idx {
                    let near = walls.near(&pack[i as usize].x, prm.support);
                    if near != 0 {
                        near_targets.push(i);
                        walls.for_each_set(near, |s| v.push((i, s)));
                    }
                }
                (v, near_targets)
            })
            .collect();
        self.parent.clear();
        self.set.clear();
        self.targets.clear();
        for (v, t) in &chunks {
            for &(p, s) in v {
                self.parent.push(p);
                self.set.push(s);
            }
            self.targets.extend_from_slice(t);
        }
        for (k, &p) in self.parent.iter().enumerate() {
            let e = &mut self.of_parent[p as usize];
            if e[1] == 0 {
                e[0] = k as u32;
            }
            e[1] += 1;
        }
        // 2. their records
        self.write_records(walls, prm, pack);
        // 3. the lists of the targets near a wall: the images of the target itself and of its
        // fluid neighbours inside the support
        let s2 = prm.support * prm.support;
        let (recs, of_parent) = (&self.recs, &self.of_parent);
        let lists: Vec<(Vec<u32>, Vec<u32>)> = self
            .targets
            .par_chunks(CHUNK / 8)
            .map(|ts| {
                let (mut counts, mut list) = (Vec::with_capacity(ts.len()), Vec::new());
                for &i in ts {
                    let i = i as usize;
                    let start = list.len();
                    let xi = Vector(pack[i].x);
                    let mut visit = |j: usize| {
                        let [a, c] = of_parent[j];
                        for k in a..a + c {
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
        // where each target's list starts (those far from every wall have empty lists)
        self.list.clear();
        let mut t = self.targets.iter();
        let mut start = 0u32;
        for (counts, list) in &lists {
            for &c in counts {
                let i = *t.next().expect("one count per target") as usize;
                self.of_target[i] = [start, c];
                start += c;
            }
            self.list.extend_from_slice(list);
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

    /// Write the standard form's m_k and p_k/ρ_k² into the images' gradient slots (what the
    /// stage pass reads of them in that form, as of the fluid's records).
    pub(super) fn set_standard_terms(&mut self, c: &Consts) {
        write_standard_terms(&mut self.recs, &self.mass, c);
    }

    /// Drop every image (a run without walls).
    pub(crate) fn clear(&mut self) {
        self.recs.clear();
        self.mass.clear();
        self.u_visc.clear();
        self.parent.clear();
        self.set.clear();
        self.of_parent.clear();
        self.of_target.clear();
        self.targets.clear();
        self.list.clear();
        self.near.clear();
        self.near_of = None;
    }
}
