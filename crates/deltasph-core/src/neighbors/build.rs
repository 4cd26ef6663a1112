//! The build sweeps of a [`NeighborList`]: counts, then the entries of each chunk of particles
//! (scalar and AVX2), in a fixed order.

use super::*;
/// What a build sweep over a chunk of particles reads: the grid, the sorted positions, the
/// positions, the squared radius and the chunk's first particle.
pub(super) type SweepArgs<'a, const D: usize> =
    (&'a CellGrid<D>, &'a [Real], &'a [Vector<D>], Real, usize);

/// Neighbour counts of the particles `start..start + counts.len()`, and each one's base: the
/// smallest index among itself and its candidates. Returns the largest span of indices (from
/// the base to the largest candidate) in the chunk, and the largest span within one row of
/// cells (that [`ListFormat::Rows`] needs).
#[inline(always)]
pub(super) fn count_chunk<const D: usize>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    counts: &mut [usize],
    bases: &mut [u32],
) -> (u32, u32) {
    let n = pos.len();
    let (mut span, mut row_span) = (0u32, 0u32);
    for (m, (cnt, base)) in counts.iter_mut().zip(bases.iter_mut()).enumerate() {
        let i = start + m;
        let pi = pos[i];
        let mut total = 0usize;
        let (mut lo, mut hi) = (i as u32, i as u32);
        g.for_each_row(i, |s, e| {
            total += count_inside::<D>(sorted, n, s, e, pi, r2max);
            let (mut rlo, mut rhi) = (u32::MAX, 0u32);
            for &j in &g.order[s..e] {
                rlo = rlo.min(j);
                rhi = rhi.max(j);
            }
            lo = lo.min(rlo);
            hi = hi.max(rhi);
            row_span = row_span.max(rhi - rlo);
        });
        *cnt = total - 1; // i itself is inside its own cell range
        *base = lo;
        span = span.max(hi - lo);
    }
    (span, row_span)
}

/// The base of a row of candidates in [`ListFormat::Rows`]: the smallest index in it.
#[inline(always)]
pub(super) fn row_base_of(order: &[u32]) -> u32 {
    order.iter().copied().fold(u32::MAX, u32::min)
}

/// The list entry types: absolute `u32` indices or `u16` offsets from the particle's (or the
/// row's) base, with the row's tag (`o << ROW_SHIFT`, [`ListFormat::Rows`]; 0 otherwise).
pub(super) trait Entry: Copy + Default + Send + Sync {
    const WIDE: bool;
    fn from(j: u32, base: u32, tag: u32) -> Self;
}

impl Entry for u32 {
    const WIDE: bool = true;
    #[inline(always)]
    fn from(j: u32, _base: u32, _tag: u32) -> Self {
        j
    }
}

impl Entry for u16 {
    const WIDE: bool = false;
    #[inline(always)]
    fn from(j: u32, base: u32, tag: u32) -> Self {
        ((j - base) | tag) as u16
    }
}

/// What the fill sweeps read besides the chunk: grid, sorted positions, positions, R².
pub(super) type Sweep<'a, const D: usize> = (&'a CellGrid<D>, &'a [Real], &'a [Vector<D>], Real);

/// Where the entries of a build go: the offsets, the per-particle bases, and the row bases
/// to fill where the list is [`ListFormat::Rows`].
pub(super) type Entries<'a> = (&'a [usize], &'a [u32], Option<&'a mut [u32]>);

/// Size `list` to `total` entries and fill it in parallel, chunk by chunk (with the AVX2 sweep
/// if `avx2`, which the caller has checked the CPU has).
pub(super) fn fill_all<const D: usize, T: Entry>(
    list: &mut Vec<T>,
    total: usize,
    (offsets, base, rows): Entries<'_>,
    (g, sorted, pos, r2max): Sweep<'_, D>,
    cutoff2: Real,
    avx2: bool,
) {
    let n = base.len();
    list.clear();
    list.reserve_exact(total);
    list.resize(total, T::default());
    let per = rows_of(D);
    // per chunk: its first particle, its entries, its row bases
    type Slice<'s, T> = (usize, &'s mut [T], Option<&'s mut [u32]>);
    let mut slices: Vec<Slice<'_, T>> = Vec::with_capacity(n.div_ceil(CHUNK));
    let mut rest: &mut [T] = list;
    let mut rows_rest = rows;
    for c in 0..n.div_ceil(CHUNK) {
        let (s, e) = (c * CHUNK, ((c + 1) * CHUNK).min(n));
        let (head, tail) = rest.split_at_mut(offsets[e] - offsets[s]);
        let rb = rows_rest.take().map(|r| {
            let (h, t) = r.split_at_mut((e - s) * per);
            rows_rest = Some(t);
            h
        });
        slices.push((s, head, rb));
        rest = tail;
    }
    slices.into_par_iter().for_each(|(s0, out, rb)| {
        let e0 = (s0 + CHUNK).min(n);
        let (args, b) = ((g, sorted, pos, r2max, s0), &base[s0..e0]);
        let seg = Segments {
            offsets: &offsets[s0..=e0],
            cutoff2,
        };
        fill_chunk_at(avx2, args, seg, out, b, rb);
    });
}

/// [`fill_chunk`], with the AVX2 sweep if `avx2` (which the caller has checked the CPU has).
#[inline(always)]
pub(super) fn fill_chunk_at<const D: usize, T: Entry>(
    avx2: bool,
    args: SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    rows: Option<&mut [u32]>,
) {
    #[cfg(target_arch = "x86_64")]
    if avx2 {
        // SAFETY: the caller passes avx2 only on CPUs with AVX2
        unsafe { fill_chunk_avx2(args, seg, out, bases, rows) };
        return;
    }
    let _ = avx2;
    fill_chunk(args, seg, out, bases, rows);
}

/// Fill the [`ListFormat::Gaps`] stream: batches of chunks are swept in parallel, each chunk's
/// neighbours as absolute indices into a scratch (the sweeps of the other formats, so the same
/// entries in the same order) and coded into its own scratch, then appended in chunk order to
/// the one stream (reused from build to build: no second copy of the list is ever held).
pub(super) fn fill_gaps<const D: usize>(
    (stream, chunk_base, starts): (&mut Vec<u8>, &mut Vec<usize>, &mut Vec<u32>),
    offsets: &[usize],
    (g, sorted, pos, r2max): Sweep<'_, D>,
    cutoff2: Real,
    avx2: bool,
) {
    /// Chunks coded before they are appended (a few MB of scratch).
    const BATCH: usize = 64;
    let n = offsets.len() - 1;
    let nc = n.div_ceil(CHUNK);
    stream.clear();
    // room for ~0.75 bytes per entry (a cell-sorted 3D cloud needs ~0.7); more grows it
    stream.reserve(offsets[n] * 3 / 4 + n);
    starts.clear();
    starts.resize(n, 0);
    chunk_base.clear();
    chunk_base.reserve_exact(nc);
    let zero = [0u32; CHUNK];
    let mut coded: Vec<Vec<u8>> = Vec::new();
    for b0 in (0..nc).step_by(BATCH) {
        let b1 = (b0 + BATCH).min(nc);
        coded.resize_with(b1 - b0, Vec::new);
        coded
            .par_iter_mut()
            .zip(starts[b0 * CHUNK..(b1 * CHUNK).min(n)].par_chunks_mut(CHUNK))
            .enumerate()
            .for_each_init(Vec::new, |abs, (k, (code, st))| {
                let (s0, e0) = ((b0 + k) * CHUNK, ((b0 + k + 1) * CHUNK).min(n));
                abs.clear();
                abs.resize(offsets[e0] - offsets[s0], 0u32);
                let seg = Segments {
                    offsets: &offsets[s0..=e0],
                    cutoff2,
                };
                let args = (g, sorted, pos, r2max, s0);
                fill_chunk_at(avx2, args, seg, abs, &zero[..e0 - s0], None);
                code.clear();
                for (m, st) in st.iter_mut().enumerate() {
                    *st = code.len() as u32;
                    let (a, b) = (
                        offsets[s0 + m] - offsets[s0],
                        offsets[s0 + m + 1] - offsets[s0],
                    );
                    encode_gaps(&abs[a..b], code);
                }
            });
        for code in &coded[..b1 - b0] {
            chunk_base.push(stream.len());
            stream.extend_from_slice(code);
        }
    }
}

/// The base and tag of row `o` (of the candidates `order[s..e]`) for particle `m` of a chunk:
/// the particle's base and no tag, or with row bases (`rows`, [`ListFormat::Rows`]) the row's
/// smallest index, recorded, and the row's number as the tag.
#[inline(always)]
pub(super) fn row_entry<const D: usize>(
    rows: &mut Option<&mut [u32]>,
    m: usize,
    o: usize,
    base: u32,
    order: &[u32],
) -> (u32, u32) {
    match rows {
        Some(r) => {
            let b = row_base_of(order);
            r[m * rows_of(D) + o] = b;
            (b, (o as u32) << ROW_SHIFT)
        }
        None => (base, 0),
    }
}

/// Where each particle's neighbours of a chunk go, and the split of each: the neighbours inside
/// the cutoff (at the build positions) first, then the skin shell, each part in cell order. The
/// passes then meet the shell, which stays mostly outside the support until the next build, as
/// whole blocks of lanes they skip.
#[derive(Clone, Copy)]
pub(super) struct Segments<'a> {
    /// Offsets of the chunk's particles (first = the chunk's start in the list).
    offsets: &'a [usize],
    cutoff2: Real,
}

impl Segments<'_> {
    /// Size the shell scratch for particle `m` of the chunk (with room for a 4-wide store).
    fn shell_for<T: Entry>(&self, m: usize, shell: &mut Vec<T>) {
        shell.clear();
        shell.resize(self.offsets[m + 1] - self.offsets[m] + 4, T::default());
    }

    /// Append the `ws` shell entries after the inside ones (cursor `w`) of particle `m`.
    fn finish<T: Entry>(&self, m: usize, out: &mut [T], w: &mut usize, shell: &[T], ws: usize) {
        out[*w..*w + ws].copy_from_slice(&shell[..ws]);
        *w += ws;
        debug_assert_eq!(*w, self.offsets[m + 1] - self.offsets[0]);
    }
}

/// The neighbours of particles `start..`, written one after another into `out` (sized by the
/// counting sweep).
#[inline(always)]
pub(super) fn fill_chunk<const D: usize, T: Entry>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    mut rows: Option<&mut [u32]>,
) {
    let n = pos.len();
    let order = &g.order;
    let mut w = 0usize;
    let mut shell = Vec::new();
    for i in start..(start + CHUNK).min(n) {
        let pi = pos[i];
        let base = bases[i - start];
        seg.shell_for(i - start, &mut shell);
        let mut ws = 0;
        g.for_each_row_numbered(i, |o, s, e| {
            let bt = row_entry::<D>(&mut rows, i - start, o, base, &order[s..e]);
            let cur = Cursors {
                out: &mut *out,
                w: &mut w,
                shell: &mut shell,
                ws: &mut ws,
            };
            fill_scalar(sorted, order, pi, i, bt, (r2max, seg.cutoff2), s..e, cur);
        });
        seg.finish(i - start, out, &mut w, &shell, ws);
    }
    debug_assert_eq!(w, out.len());
}

/// The write cursors of one particle: inside entries into `out` at `w`, shell entries into
/// `shell` at `ws`.
pub(super) struct Cursors<'a, T> {
    out: &'a mut [T],
    w: &'a mut usize,
    shell: &'a mut [T],
    ws: &'a mut usize,
}

/// The neighbours of particle `i` among the slots `slots` of the cell order, written at the
/// cursors `c` (inside the cutoff: `r2.1`; in the list: `r2.0`) as entries of base and tag
/// `(base, tag)`.
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub(super) fn fill_scalar<const D: usize, T: Entry>(
    sorted: &[Real],
    order: &[u32],
    pi: Vector<D>,
    i: usize,
    (base, tag): (u32, u32),
    (r2max, cut2): (Real, Real),
    slots: std::ops::Range<usize>,
    c: Cursors<'_, T>,
) {
    let n = order.len();
    for m in slots {
        let mut d2 = 0.0;
        for k in 0..D {
            let d = sorted[k * n + m] - pi[k];
            d2 += d * d;
        }
        // branch-free: always write the candidate at both cursors, advance the one it belongs
        // to, if any
        let j = order[m];
        let other = j as usize != i;
        let near = d2 < cut2;
        let inside = near & other;
        let shell = (d2 < r2max) & !near & other;
        let e = T::from(j, base, tag);
        if *c.w < c.out.len() {
            c.out[*c.w] = e;
        }
        *c.w += inside as usize;
        c.shell[*c.ws] = e;
        *c.ws += shell as usize;
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
pub(super) unsafe fn count_chunk_avx2<const D: usize>(
    args: SweepArgs<'_, D>,
    counts: &mut [usize],
    bases: &mut [u32],
) -> (u32, u32) {
    count_chunk(args, counts, bases)
}

/// Store the lanes of `js` (minus the base, with the tag) that `perm` lists, packed to the
/// front, at `at`.
///
/// # Safety
/// AVX2, and `at` has room for 4 entries.
#[cfg(target_arch = "x86_64")]
#[inline]
#[target_feature(enable = "avx2,popcnt")]
pub(super) unsafe fn compact_store<T: Entry>(
    js: std::arch::x86_64::__m128i,
    (basev, tagv): (std::arch::x86_64::__m128i, std::arch::x86_64::__m128i),
    perm: &[i32; 4],
    at: *mut T,
) {
    use std::arch::x86_64::*;
    // SAFETY: see the function's contract
    unsafe {
        let perm = _mm_loadu_si128(perm.as_ptr() as *const __m128i);
        let packed = _mm_sub_epi32(
            _mm_castps_si128(_mm_permutevar_ps(_mm_castsi128_ps(js), perm)),
            basev,
        );
        if T::WIDE {
            _mm_storeu_si128(at as *mut __m128i, packed);
        } else {
            // every candidate index is ≥ the base and within 2¹⁶ of it (or, with a tag,
            // within 2¹² of the row's base, so that the tag's bits are free)
            let p16 = _mm_packus_epi32(_mm_or_si128(packed, tagv), packed);
            _mm_storel_epi64(at as *mut __m128i, p16);
        }
    }
}

/// [`fill_chunk`] with AVX2: four candidates at a time, compacted with a permutation table
/// (the same distance test, so the same list).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,popcnt")]
pub(super) unsafe fn fill_chunk_avx2<const D: usize, T: Entry>(
    (g, sorted, pos, r2max, start): SweepArgs<'_, D>,
    seg: Segments<'_>,
    out: &mut [T],
    bases: &[u32],
    mut rows: Option<&mut [u32]>,
) {
    use std::arch::x86_64::*;
    // for each 4-bit mask, the lanes to keep, packed to the front
    const LUT: [[i32; 4]; 16] = {
        let mut t = [[0i32; 4]; 16];
        let mut m = 0;
        while m < 16 {
            let mut w = 0;
            let mut l = 0;
            while l < 4 {
                if m & (1 << l) != 0 {
                    t[m][w] = l;
                    w += 1;
                }
                l += 1;
            }
            m += 1;
        }
        t
    };
    let n = pos.len();
    let order = &g.order;
    let len = out.len();
    let r2v = _mm256_set1_pd(r2max);
    let c2v = _mm256_set1_pd(seg.cutoff2);
    let mut w = 0usize;
    let mut shell: Vec<T> = Vec::new();
    for i in start..(start + CHUNK).min(n) {
        let pi = pos[i];
        let base = bases[i - start];
        seg.shell_for(i - start, &mut shell);
        let mut ws = 0usize;
        let iv = _mm_set1_epi32(i as i32);
        let mut piv = [_mm256_setzero_pd(); D];
        for k in 0..D {
            piv[k] = _mm256_set1_pd(pi[k]);
        }
        g.for_each_row_numbered(i, |o, s, e| {
            let bt = row_entry::<D>(&mut rows, i - start, o, base, &order[s..e]);
            let bv = (_mm_set1_epi32(bt.0 as i32), _mm_set1_epi32(bt.1 as i32));
            let mut m = s;
            while m + 4 <= e && w + 4 <= len {
                // SAFETY: m + 4 <= e <= n and w + 4 <= len bound every access
                unsafe {
                    let mut d2 = _mm256_setzero_pd();
                    for k in 0..D {
                        let d =
                            _mm256_sub_pd(_mm256_loadu_pd(sorted.as_ptr().add(k * n + m)), piv[k]);
                        d2 = if k == 0 {
                            _mm256_mul_pd(d, d)
                        } else {
                            _mm256_add_pd(d2, _mm256_mul_pd(d, d))
                        };
                    }
                    let near = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, r2v));
                    let inner = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(d2, c2v));
                    let js = _mm_loadu_si128(order.as_ptr().add(m) as *const __m128i);
                    let me = _mm_movemask_ps(_mm_castsi128_ps(_mm_cmpeq_epi32(js, iv)));
                    let keep_in = (inner & !me) as usize;
                    let keep_shell = (near & !inner & !me) as usize;
                    compact_store(js, bv, &LUT[keep_in], out.as_mut_ptr().add(w));
                    w += keep_in.count_ones() as usize;
                    // the shell scratch has 4 slots more than the particle's neighbours
                    compact_store(js, bv, &LUT[keep_shell], shell.as_mut_ptr().add(ws));
                    ws += keep_shell.count_ones() as usize;
                }
                m += 4;
            }
            let cur = Cursors {
                out: &mut *out,
                w: &mut w,
                shell: &mut shell,
                ws: &mut ws,
            };
            fill_scalar(sorted, order, pi, i, bt, (r2max, seg.cutoff2), m..e, cur);
        });
        seg.finish(i - start, out, &mut w, &shell, ws);
    }
    debug_assert_eq!(w, out.len());
}

/// Number of slots m in `s..e` whose sorted position is closer than √r2max to `pi`
/// (branch-free, so it vectorizes; the same test as the fill sweep).
#[inline(always)]
pub(super) fn count_inside<const D: usize>(
    sorted: &[Real],
    n: usize,
    s: usize,
    e: usize,
    pi: Vector<D>,
    r2max: Real,
) -> usize {
    let mut c = 0usize;
    for m in s..e {
        let mut d2 = 0.0;
        for k in 0..D {
            let d = sorted[k * n + m] - pi[k];
            d2 += d * d;
        }
        c += (d2 < r2max) as usize;
    }
    c
}
