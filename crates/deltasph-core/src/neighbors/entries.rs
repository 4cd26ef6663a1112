//! How a particle's neighbours are stored and read back: [`Neighbours`] (16-bit offsets from a
//! base or from row bases, 32-bit indices, nibble-coded gaps: [`encode_gaps`], [`GapStream`]).

use super::*;
/// Code the indices `js` of one particle ([`ListFormat::Gaps`]) as nibbles appended to `out`
/// from a fresh byte (low half of a byte first): with `prev` the previous index (initially
/// u32::MAX, so that the first step is j + 1, wrapping), the step d = j − prev is
/// - one nibble d for 1 ≤ d ≤ 15 (~90% of the entries of a cell-sorted 3D cloud);
/// - a 0 then d − 16 in 4 nibbles for 16 ≤ d < 16 + 0xffff;
/// - a 0, the 4 nibbles 0xffff, then j in 8 nibbles for any other (a step back, a far row).
pub fn encode_gaps(js: &[u32], out: &mut Vec<u8>) {
    let mut half = false;
    let mut put = |v: u32, k: u32| {
        for s in 0..k {
            let x = ((v >> (4 * s)) & 15) as u8;
            if half {
                *out.last_mut().expect("a half-filled byte") |= x << 4;
            } else {
                out.push(x);
            }
            half = !half;
        }
    };
    let mut prev = u32::MAX;
    for &j in js {
        let d = j.wrapping_sub(prev);
        if (1..=15).contains(&d) {
            put(d, 1);
        } else if (16..16 + 0xffff).contains(&d) {
            put(0, 1);
            put(d - 16, 4);
        } else {
            put(0, 1);
            put(0xffff, 4);
            put(j, 8);
        }
        prev = j;
    }
}

/// A reader of one particle's [`ListFormat::Gaps`] entries ([`encode_gaps`]).
#[derive(Clone, Copy, Debug)]
pub struct GapStream<'a> {
    bytes: &'a [u8],
    nib: usize,
    prev: u32,
}

impl<'a> GapStream<'a> {
    /// The stream whose first nibble is the low half of `bytes[0]`.
    pub fn new(bytes: &'a [u8]) -> Self {
        GapStream {
            bytes,
            nib: 0,
            prev: u32::MAX,
        }
    }

    #[inline(always)]
    fn nibbles(&mut self, k: usize) -> u32 {
        let mut v = 0;
        for s in 0..k {
            let b = self.bytes[self.nib >> 1];
            v |= (((b >> ((self.nib & 1) << 2)) & 15) as u32) << (4 * s);
            self.nib += 1;
        }
        v
    }

    /// The next four indices (the caller knows there are four more): at once where the next
    /// four nibbles are four small steps (the usual case), else one at a time.
    #[inline(always)]
    pub fn next4(&mut self) -> [u32; 4] {
        let at = self.nib >> 1;
        if let Some(w) = self.bytes.get(at..at + 4) {
            let w = u32::from_le_bytes([w[0], w[1], w[2], w[3]]) >> ((self.nib & 1) << 2);
            let q = w & 0xffff;
            // no nibble of q is 0 (the escape): four steps of 1–15
            if (q.wrapping_sub(0x1111) & !q & 0x8888) == 0 {
                let a0 = self.prev.wrapping_add(q & 15);
                let a1 = a0 + ((q >> 4) & 15);
                let a2 = a1 + ((q >> 8) & 15);
                let a3 = a2 + (q >> 12);
                self.prev = a3;
                self.nib += 4;
                return [a0, a1, a2, a3];
            }
        }
        [
            self.next_index(),
            self.next_index(),
            self.next_index(),
            self.next_index(),
        ]
    }

    /// The next index (the caller knows how many there are).
    #[inline(always)]
    pub fn next_index(&mut self) -> u32 {
        let v = self.nibbles(1);
        self.prev = if v != 0 {
            self.prev.wrapping_add(v)
        } else {
            let x = self.nibbles(4);
            if x != 0xffff {
                self.prev.wrapping_add(16 + x)
            } else {
                self.nibbles(8)
            }
        };
        self.prev
    }
}

/// The neighbours of one particle, as stored: see [`NeighborList::of`].
#[derive(Clone, Copy, Debug)]
pub enum Neighbours<'a> {
    /// Index = `base` + offset.
    Narrow {
        /// The smallest index in the cells scanned for the particle (every neighbour's index is
        /// at least this).
        base: u32,
        /// The candidates' offsets from `base`, in list order.
        list: &'a [u16],
    },
    /// Index = `bases[e >> 12]` + `e & 0xfff` ([`ListFormat::Rows`]).
    Rows {
        /// The smallest index in each of the 3^(D−1) rows of cells scanned for the particle.
        bases: &'a [u32],
        /// The entries, in list order: the row in the top 4 bits, the offset from its base in the
        /// low 12.
        list: &'a [u16],
    },
    /// Absolute indices, in list order ([`ListFormat::Wide`]).
    Wide(&'a [u32]),
    /// `len` indices coded as steps ([`ListFormat::Gaps`]): read in order.
    Gaps {
        /// The coded steps, positioned at the particle's first entry.
        stream: GapStream<'a>,
        /// The number of neighbours.
        len: usize,
    },
}

impl<'a> Neighbours<'a> {
    /// The number of neighbours.
    pub fn len(&self) -> usize {
        match self {
            Neighbours::Narrow { list, .. } | Neighbours::Rows { list, .. } => list.len(),
            Neighbours::Wide(l) => l.len(),
            Neighbours::Gaps { len, .. } => *len,
        }
    }

    /// True if there is no neighbour.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The k-th neighbour's index (for [`ListFormat::Gaps`] by decoding the k before it:
    /// iterate instead).
    #[inline(always)]
    pub fn get(&self, k: usize) -> u32 {
        match self {
            Neighbours::Narrow { base, list } => base + list[k] as u32,
            Neighbours::Rows { bases, list } => row_index(bases, list[k]),
            Neighbours::Wide(l) => l[k],
            Neighbours::Gaps { stream, len } => {
                assert!(k < *len, "neighbour {k} of {len}");
                let mut s = *stream;
                (0..k).for_each(|_| {
                    s.next_index();
                });
                s.next_index()
            }
        }
    }

    /// True if `j` is a neighbour (a linear search).
    pub fn contains(&self, j: u32) -> bool {
        self.into_iter().any(|x| x == j)
    }

    /// The neighbours' indices in list order.
    pub fn to_vec(&self) -> Vec<u32> {
        self.into_iter().collect()
    }
}

impl<'a> IntoIterator for Neighbours<'a> {
    type Item = u32;
    type IntoIter = NeighboursIter<'a>;
    fn into_iter(self) -> NeighboursIter<'a> {
        NeighboursIter { nb: self, k: 0 }
    }
}

impl<'a> IntoIterator for &Neighbours<'a> {
    type Item = u32;
    type IntoIter = NeighboursIter<'a>;
    fn into_iter(self) -> NeighboursIter<'a> {
        NeighboursIter { nb: *self, k: 0 }
    }
}

/// The index a [`ListFormat::Rows`] entry stands for.
#[inline(always)]
pub fn row_index(bases: &[u32], e: u16) -> u32 {
    bases[(e >> ROW_SHIFT) as usize] + (e & ROW_MASK) as u32
}

/// Iterator over [`Neighbours`].
pub struct NeighboursIter<'a> {
    nb: Neighbours<'a>,
    k: usize,
}

impl Iterator for NeighboursIter<'_> {
    type Item = u32;
    #[inline(always)]
    fn next(&mut self) -> Option<u32> {
        if self.k < self.nb.len() {
            self.k += 1;
            Some(match &mut self.nb {
                Neighbours::Gaps { stream, .. } => stream.next_index(),
                nb => nb.get(self.k - 1),
            })
        } else {
            None
        }
    }
}
