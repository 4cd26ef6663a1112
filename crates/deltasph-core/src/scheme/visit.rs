//! How the passes visit a neighbour list: in blocks of [`LANES`] indices, the last block padded
//! ([`for_each_block!`]), with the compact list formats decoded first ([`decoded`]).

use super::lane::LANES;
use crate::neighbors::Neighbours;

/// `nb` with the entries of a [`Neighbours::Gaps`] list decoded into `buf` (as
/// [`Neighbours::Wide`]), other formats as they are: what the passes visit in blocks. Decoding
/// first, outside the vectorized blocks, keeps the code's branches out of the pass's work.
#[inline(always)]
pub(crate) fn decoded<'a>(nb: Neighbours<'a>, buf: &'a mut GapBuffer) -> Neighbours<'a> {
    match nb {
        Neighbours::Gaps { stream, len } => Neighbours::Wide(buf.decode(stream, len)),
        nb => nb,
    }
}

/// Room for the decoded indices of a [`Neighbours::Gaps`] list: on the stack up to
/// [`GapBuffer::STACK`] neighbours (left uninitialized until decoded), else on the heap.
pub(crate) struct GapBuffer {
    stack: std::mem::MaybeUninit<[u32; GapBuffer::STACK]>,
    heap: Vec<u32>,
}

impl GapBuffer {
    const STACK: usize = 1024;

    #[inline(always)]
    pub(crate) fn new() -> Self {
        GapBuffer {
            stack: std::mem::MaybeUninit::uninit(),
            heap: Vec::new(),
        }
    }

    /// The `len` indices of `stream`.
    #[inline(always)]
    pub(crate) fn decode(
        &mut self,
        mut stream: crate::neighbors::GapStream<'_>,
        len: usize,
    ) -> &[u32] {
        if len > Self::STACK {
            self.heap.clear();
            self.heap.extend((0..len).map(|_| stream.next_index()));
            return &self.heap;
        }
        let base = self.stack.as_mut_ptr() as *mut u32;
        let mut k = 0;
        while k + LANES <= len {
            let b = stream.next4();
            // SAFETY: k + 4 <= len <= STACK
            unsafe { std::ptr::copy_nonoverlapping(b.as_ptr(), base.add(k), LANES) };
            k += LANES;
        }
        while k < len {
            // SAFETY: k < len <= STACK
            unsafe { base.add(k).write(stream.next_index()) };
            k += 1;
        }
        // SAFETY: the first len entries were written above
        unsafe { std::slice::from_raw_parts(base, len) }
    }
}

/// Visit the neighbour list of particle `i` in blocks of [`LANES`]: the body runs for every
/// full block, then for the rest padded with index `i` (a macro rather than a function taking
/// closures, so that everything inlines into the `target_feature` task). The body sees the
/// block's absolute indices `idx` and its number of real neighbours `n` (lanes `n..` are padding).
macro_rules! for_each_block {
    ($list:expr, $i:expr, |$idx:ident, $n:ident| $body:expr) => {{
        // absolute indices of the neighbours k..k + LANES (decoded from the list's entries)
        match $list {
            Neighbours::Wide(list) => {
                for_each_block!(@decoded list, $i, |e: u32| e, |$idx, $n| $body)
            }
            // decoded by the passes before they reach the blocks ([`decoded`])
            Neighbours::Gaps { .. } => unreachable!("a gap list reached the blocks undecoded"),
            Neighbours::Rows { bases, list } => for_each_block!(
                @decoded list, $i, |e: u16| crate::neighbors::row_index(bases, e),
                |$idx, $n| $body
            ),
            Neighbours::Narrow { base, list } => {
                for_each_block!(@decoded list, $i, |e: u16| base + e as u32, |$idx, $n| $body)
            }
        }
    }};
    // the entries of a list, `$decode` giving the index of each
    (@decoded $list:expr, $i:expr, $decode:expr, |$idx:ident, $n:ident| $body:expr) => {{
        let decode = $decode;
        let mut chunks = $list.chunks_exact(LANES);
        for c in &mut chunks {
            let abs: [u32; LANES] = std::array::from_fn(|l| decode(c[l]));
            let $idx = &abs;
            let $n = LANES;
            $body;
        }
        let rest = chunks.remainder();
        if !rest.is_empty() {
            let mut tail = [$i as u32; LANES];
            for (t, &r) in tail.iter_mut().zip(rest) {
                *t = decode(r);
            }
            let $idx = &tail;
            let $n = rest.len();
            $body;
        }
    }};
}
pub(super) use for_each_block;
