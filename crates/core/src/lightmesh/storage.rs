//! Sparse, lock-free storage of the light mesh's masks.
//!
//! Everything lives in one [`Heap`] of 64-bit words per mesh, addressed by
//! 32-bit word offsets (0 is "none"): tree nodes, bricks, palette blocks.
//! Offsets instead of pointers halve the tree's nodes, and a mask's offset is
//! its handle ([`LightMesh::mask`](super::LightMesh::mask)).
//!
//! - A **node** is [`NODE_WORDS`] words: 64 children of 32 bits, two per word.
//! - A **brick** holds 4 x 4 x 4 light points: 4 words of 4-bit cells, a header
//!   word (bits 0-7: palette slots handed out; bits 32-63: the first overflow
//!   block), then [`INLINE`] palette slots of one mask each.
//! - A cell is [`EMPTY`], [`BUSY`] (some thread is tracing it), `FIRST_ID + s`
//!   for palette slot `s < DIRECT`, or [`ESCAPED`]: its slot is a byte in the
//!   brick's wide table (8 words, allocated for the few bricks whose palettes
//!   pass [`DIRECT`] masks).
//! - Overflow **blocks** carry the palette past the inline slots, sized by
//!   [`BLOCK_CAPS`] (growing by about 1.5): a header word (bits 0-31: the next
//!   block; bits 32-63, first block only: the wide table), then the slots.
//!
//! Masks are deduplicated within their brick only: neighbouring light points
//! mostly see the same lights, so a brick holds a few distinct masks, and
//! storing them in its palette costs less than ids into a global table of
//! distinct masks plus that table's hash sets (`docs/PERFORMANCE.md`,
//! "Storage"). Every link (child, block, wide table) is created once by
//! compare-and-swap on its half word; a thread that loses leaves its zeroed
//! record unused (counted in the bytes, and rare: two threads creating the
//! same link at once).

use std::alloc::Layout;
use std::ptr;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};

use super::{BRICK_BITS, FAN, FAN_BITS};

pub(super) const EMPTY: u8 = 0;
pub(super) const BUSY: u8 = 1;
pub(super) const FIRST_ID: u8 = 2;
/// Cell value of a cell whose slot is in the wide table.
pub(super) const ESCAPED: u8 = 15;
/// Palette slots a cell value names directly (`FIRST_ID ..= 14`).
const DIRECT: usize = (ESCAPED - FIRST_ID) as usize;
/// Light points per brick.
const CELLS: usize = 1 << (3 * BRICK_BITS);
/// Palette slots inside a brick (measured on `street`: half of the bricks
/// hold at most four distinct masks).
const INLINE: usize = 4;
/// Slots of the overflow blocks, in order: with the inline ones, one per
/// cell, the most a brick can need.
const BLOCK_CAPS: [usize; 7] = [3, 4, 6, 9, 13, 19, 6];
const _: () = {
    let mut sum = INLINE;
    let mut i = 0;
    while i < BLOCK_CAPS.len() {
        sum += BLOCK_CAPS[i];
        i += 1;
    }
    assert!(sum == CELLS);
    // The wide table hangs off the first block, which every escaped slot
    // (>= DIRECT) implies.
    assert!(DIRECT >= INLINE);
};
/// Words of a tree node: `FAN` 32-bit children.
const NODE_WORDS: usize = FAN / 2;
/// Words of a brick before its palette: cells and header.
const BRICK_HEAD: usize = CELLS / 16 + 1;
const WIDE_WORDS: usize = CELLS / 8;

/// Words in each of the heap's first four segments; segments `4q .. 4q + 3`
/// hold `SEGMENT0 << q` each, so the heap grows by about 19% at a time.
const SEGMENT0: usize = 1024;
/// Enough segments for 2^32 words.
const SEGMENTS: usize = 84;

/// Segment and index within it of word `at`. Segment `4q + r` starts at
/// `SEGMENT0 ((4 + r) 2^q - 4)`.
#[inline]
fn segment_of(at: usize) -> (usize, usize) {
    let x = at / SEGMENT0 + 4;
    let q = x.ilog2() as usize - 2;
    let r = (x >> q) - 4;
    (4 * q + r, at - SEGMENT0 * (((4 + r) << q) - 4))
}

fn segment_len(s: usize) -> usize {
    SEGMENT0 << (s / 4)
}

/// `n` zeroed words. Zeroed pages come from the allocator untouched (for
/// large segments, lazily mapped by the OS), so the unused tail of the last
/// segment costs address space, not memory.
fn zeroed(n: usize) -> Box<[AtomicU64]> {
    let layout = Layout::array::<AtomicU64>(n).expect("segment size fits a layout");
    // SAFETY: `n > 0`, so the layout has a non-zero size; all-zero bytes are a
    // valid `AtomicU64`; the box frees with the same layout (`[AtomicU64]` of
    // length `n`).
    unsafe {
        let p = std::alloc::alloc_zeroed(layout).cast::<AtomicU64>();
        if p.is_null() {
            std::alloc::handle_alloc_error(layout);
        }
        Box::from_raw(ptr::slice_from_raw_parts_mut(p, n))
    }
}

/// Append-only words, zeroed, in segments published once.
struct Heap {
    segments: [OnceLock<Box<[AtomicU64]>>; SEGMENTS],
    /// Words claimed so far (word 0 is never handed out: offset 0 is "none").
    next: AtomicU64,
}

impl Heap {
    fn new() -> Self {
        Self {
            segments: std::array::from_fn(|_| OnceLock::new()),
            next: AtomicU64::new(1),
        }
    }

    /// `n` fresh zeroed words in one segment.
    fn alloc(&self, n: usize) -> u32 {
        loop {
            let at = self.next.fetch_add(n as u64, Ordering::Relaxed) as usize;
            assert!(
                at + n < u32::MAX as usize,
                "light mesh storage over 32 GiB: use a larger mesh step or fewer lights"
            );
            let (s, i) = segment_of(at);
            if i + n <= segment_len(s) {
                self.segments[s].get_or_init(|| zeroed(segment_len(s)));
                return at as u32;
            }
            // The claim straddles two segments: its words stay unused.
        }
    }

    #[inline]
    fn words(&self, at: u32, n: usize) -> &[AtomicU64] {
        let (s, i) = segment_of(at as usize);
        let seg = self.segments[s]
            .get()
            .expect("allocated words have segments");
        &seg[i..i + n]
    }

    #[inline]
    fn word(&self, at: u32) -> &AtomicU64 {
        &self.words(at, 1)[0]
    }

    /// Bytes held: every segment below the current one, and the current one
    /// up to the last word claimed, rounded up to a 4 KiB page.
    fn bytes(&self) -> usize {
        let next = self.next.load(Ordering::Relaxed) as usize;
        let (cur, i) = segment_of(next);
        let mut words = 0;
        for (s, seg) in self.segments.iter().enumerate() {
            if seg.get().is_some() {
                words += if s < cur {
                    segment_len(s)
                } else if s == cur {
                    i.next_multiple_of(512).min(segment_len(s))
                } else {
                    0
                };
            }
        }
        words * 8
    }
}

/// Child of a node at `level` (0: the nodes above bricks) on the way to `c`.
#[inline]
fn child_slot(c: [u32; 3], level: u32) -> u32 {
    let shift = BRICK_BITS + FAN_BITS * level;
    let m = (1 << FAN_BITS) - 1;
    ((c[0] >> shift) & m)
        | (((c[1] >> shift) & m) << FAN_BITS)
        | (((c[2] >> shift) & m) << (2 * FAN_BITS))
}

/// A worker's shortcut into a tree (`Store::brick_near`).
#[derive(Clone, Copy, Debug, Default)]
pub struct Finger {
    key: Option<(u64, usize)>,
    region: [u32; 3],
    node: u32,
}

/// One level's sparse radix tree: `depth` levels of nodes above bricks.
#[derive(Clone, Copy, Debug)]
pub(super) struct Tree {
    depth: u32,
    root: u32,
}

impl Tree {
    /// The shape of a tree whose coordinates go up to `max_dim - 1` on every
    /// axis; [`Store::plant`] gives it a root.
    pub(super) fn new(max_dim: u64) -> Self {
        let bits = 64 - (max_dim.max(2) - 1).leading_zeros();
        let depth = bits.saturating_sub(BRICK_BITS).div_ceil(FAN_BITS).max(1);
        Self { depth, root: 0 }
    }
}

/// The cell of a light point: the word holding its 4 bits, and their shift.
#[derive(Clone, Copy)]
pub(super) struct Cell<'a> {
    word: &'a AtomicU64,
    shift: u32,
}

impl Cell<'_> {
    #[inline]
    pub(super) fn load(&self) -> u8 {
        ((self.word.load(Ordering::Acquire) >> self.shift) & 15) as u8
    }

    /// Moves the cell from [`EMPTY`] to [`BUSY`]; `false` if it was not empty.
    pub(super) fn claim(&self) -> bool {
        let mut v = self.word.load(Ordering::Acquire);
        loop {
            if (v >> self.shift) & 15 != EMPTY as u64 {
                return false;
            }
            let busy = v | (BUSY as u64) << self.shift;
            match self
                .word
                .compare_exchange_weak(v, busy, Ordering::Acquire, Ordering::Acquire)
            {
                Ok(_) => return true,
                Err(now) => v = now,
            }
        }
    }

    /// From [`BUSY`] (this thread's claim) to `value`, published.
    pub(super) fn publish(&self, value: u8) {
        self.word
            .fetch_xor(((BUSY ^ value) as u64) << self.shift, Ordering::Release);
    }

    /// From [`BUSY`] back to [`EMPTY`] (tracing failed; someone retries).
    pub(super) fn release(&self) {
        self.word
            .fetch_xor((BUSY as u64) << self.shift, Ordering::Release);
    }

    /// From [`EMPTY`] straight to `value`; `false` if the cell was not empty.
    pub(super) fn fill(&self, value: u8) -> bool {
        let old = self
            .word
            .fetch_or((value as u64) << self.shift, Ordering::Release);
        (old >> self.shift) & 15 == EMPTY as u64
    }
}

/// Storage of one light mesh: the heap and its counters.
pub(super) struct Store {
    heap: Heap,
    /// Words per stored value: a mask and what comes with it.
    pub(super) value_words: usize,
    /// Of these, the mask's: `ceil(nL / 64)`.
    pub(super) mask_words: usize,
    brick_words: usize,
    nodes: AtomicUsize,
    bricks: AtomicUsize,
    blocks: AtomicUsize,
    masks: AtomicUsize,
}

/// Counts of what a [`Store`] holds.
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct StoreCounts {
    pub nodes: usize,
    pub bricks: usize,
    /// Overflow blocks of palettes.
    pub blocks: usize,
    /// Masks in palettes (distinct within each brick).
    pub masks: usize,
    pub bytes: usize,
}

impl Store {
    /// Storage for masks of `lights` bits, each followed by `extra` words
    /// (equal values are shared within a brick, extra words included).
    pub(super) fn new(lights: usize, extra: usize) -> Self {
        let mask_words = lights.div_ceil(64).max(1);
        let words = mask_words + extra;
        Self {
            heap: Heap::new(),
            value_words: words,
            mask_words,
            brick_words: BRICK_HEAD + INLINE * words,
            nodes: AtomicUsize::new(0),
            bricks: AtomicUsize::new(0),
            blocks: AtomicUsize::new(0),
            masks: AtomicUsize::new(0),
        }
    }

    pub(super) fn counts(&self) -> StoreCounts {
        StoreCounts {
            nodes: self.nodes.load(Ordering::Relaxed),
            bricks: self.bricks.load(Ordering::Relaxed),
            blocks: self.blocks.load(Ordering::Relaxed),
            masks: self.masks.load(Ordering::Relaxed),
            bytes: self.heap.bytes(),
        }
    }

    /// Gives `tree` its root node.
    pub(super) fn plant(&self, tree: &mut Tree) {
        tree.root = self.heap.alloc(NODE_WORDS);
        self.nodes.fetch_add(1, Ordering::Relaxed);
    }

    /// The record that half `half` (0: bits 0-31, 1: bits 32-63) of word `at`
    /// links to, created (`words` zeroed words, counted in `count`) if absent.
    #[inline]
    fn link(&self, at: u32, half: u32, words: usize, count: &AtomicUsize) -> u32 {
        let w = self.heap.word(at);
        let shift = 32 * half;
        let v = w.load(Ordering::Acquire);
        let c = (v >> shift) as u32;
        if c != 0 {
            return c;
        }
        self.create_link(w, shift, words, count)
    }

    #[cold]
    fn create_link(&self, w: &AtomicU64, shift: u32, words: usize, count: &AtomicUsize) -> u32 {
        let fresh = self.heap.alloc(words);
        let mut v = w.load(Ordering::Acquire);
        loop {
            let c = (v >> shift) as u32;
            if c != 0 {
                // Another thread linked first; `fresh` stays unused.
                return c;
            }
            match w.compare_exchange_weak(
                v,
                v | (fresh as u64) << shift,
                Ordering::AcqRel,
                Ordering::Acquire,
            ) {
                Ok(_) => {
                    count.fetch_add(1, Ordering::Relaxed);
                    return fresh;
                }
                Err(now) => v = now,
            }
        }
    }

    /// The link in half `half` of word `at`, known to exist.
    #[inline]
    fn linked(&self, at: u32, half: u32) -> u32 {
        (self.heap.word(at).load(Ordering::Acquire) >> (32 * half)) as u32
    }

    /// The brick of `tree` holding lattice point `c`, created if absent.
    #[inline]
    pub(super) fn brick(&self, tree: &Tree, c: [u32; 3]) -> u32 {
        self.brick_in(self.bottom(tree, c), c)
    }

    /// [`Store::brick`] through `finger`, which remembers the last node above
    /// bricks that a lookup of the tree with key `key` went through: lookups
    /// near the last one (most of a worker's) skip the descent.
    #[inline]
    pub(super) fn brick_near(
        &self,
        tree: &Tree,
        key: (u64, usize),
        c: [u32; 3],
        finger: &mut Finger,
    ) -> u32 {
        let region = c.map(|x| x >> (BRICK_BITS + FAN_BITS));
        if finger.key != Some(key) || finger.region != region {
            *finger = Finger {
                key: Some(key),
                region,
                node: self.bottom(tree, c),
            };
        }
        self.brick_in(finger.node, c)
    }

    /// The node of `tree` whose children are bricks, on the way to `c`.
    fn bottom(&self, tree: &Tree, c: [u32; 3]) -> u32 {
        let mut node = tree.root;
        for level in (1..tree.depth).rev() {
            node = self.link(
                node + child_slot(c, level) / 2,
                child_slot(c, level) % 2,
                NODE_WORDS,
                &self.nodes,
            );
        }
        node
    }

    /// The brick holding `c` under `bottom`, a node above bricks.
    #[inline]
    fn brick_in(&self, bottom: u32, c: [u32; 3]) -> u32 {
        let slot = child_slot(c, 0);
        self.link(bottom + slot / 2, slot % 2, self.brick_words, &self.bricks)
    }

    /// Cell `j` of `brick`.
    #[inline]
    pub(super) fn cell(&self, brick: u32, j: usize) -> Cell<'_> {
        Cell {
            word: self.heap.word(brick + (j / 16) as u32),
            shift: 4 * (j % 16) as u32,
        }
    }

    /// Word offset of palette slot `s` of `brick`, creating its block if
    /// `create`.
    #[inline]
    fn slot(&self, brick: u32, s: usize, create: bool) -> u32 {
        if s < INLINE {
            return brick + (BRICK_HEAD + s * self.value_words) as u32;
        }
        self.block_slot(brick, s - INLINE, create)
    }

    /// Slot `INLINE + s` of `brick`, in its overflow blocks.
    fn block_slot(&self, brick: u32, s: usize, create: bool) -> u32 {
        let mut s = s;
        // The first block hangs off the brick's header, each next one off the
        // block before it.
        let (mut at, mut half) = (brick + BRICK_HEAD as u32 - 1, 1);
        for cap in BLOCK_CAPS {
            let block = if create {
                self.link(at, half, 1 + cap * self.value_words, &self.blocks)
            } else {
                self.linked(at, half)
            };
            if s < cap {
                return block + (1 + s * self.value_words) as u32;
            }
            s -= cap;
            (at, half) = (block, 0);
        }
        unreachable!("a brick has at most {CELLS} slots")
    }

    /// The brick's wide table (created if `create`).
    fn wide(&self, brick: u32, create: bool) -> u32 {
        let first = self.linked(brick + BRICK_HEAD as u32 - 1, 1);
        if create {
            self.link(first, 1, WIDE_WORDS, &self.blocks)
        } else {
            self.linked(first, 1)
        }
    }

    /// Palette slot of cell `j` of `brick`, whose published value is `v`.
    #[inline]
    fn slot_of(&self, brick: u32, j: usize, v: u8) -> usize {
        if v < ESCAPED {
            return (v - FIRST_ID) as usize;
        }
        let w = self.heap.word(self.wide(brick, false) + (j / 8) as u32);
        ((w.load(Ordering::Acquire) >> (8 * (j % 8))) & 0xff) as usize
    }

    /// Handle of the mask of cell `j` of `brick`, whose published value is
    /// `v` (at least [`FIRST_ID`]).
    #[inline]
    pub(super) fn handle(&self, brick: u32, j: usize, v: u8) -> u32 {
        let s = self.slot_of(brick, j, v);
        self.slot(brick, s, false)
    }

    /// The words of the value with handle `h`: the mask, then its extra
    /// words.
    #[inline]
    pub(super) fn mask(&self, h: u32) -> &[AtomicU64] {
        self.heap.words(h, self.value_words)
    }

    /// Stores `mask` for cell `j` of `brick`: in the slot of a published cell
    /// of the brick with the same mask, else in a new slot. Returns the value
    /// to publish in the cell (with, for an escaped slot, the wide table
    /// written first). Only the thread that owns cell `j` calls it.
    pub(super) fn put(&self, brick: u32, j: usize, mask: &[u64]) -> u8 {
        let s = match self.find(brick, mask) {
            Some(s) => s,
            None => {
                let header = self.heap.word(brick + BRICK_HEAD as u32 - 1);
                let s = (header.fetch_add(1, Ordering::AcqRel) & 0xff) as usize;
                // Each cell appends at most once.
                assert!(s < CELLS, "a brick palette outgrew its cells");
                let at = self.slot(brick, s, true);
                for (w, &m) in self.heap.words(at, self.value_words).iter().zip(mask) {
                    w.store(m, Ordering::Relaxed);
                }
                self.masks.fetch_add(1, Ordering::Relaxed);
                s
            }
        };
        if s < DIRECT {
            return FIRST_ID + s as u8;
        }
        let w = self.heap.word(self.wide(brick, true) + (j / 8) as u32);
        let shift = 8 * (j % 8);
        w.fetch_and(!(0xff << shift), Ordering::Relaxed);
        w.fetch_or((s as u64) << shift, Ordering::Relaxed);
        ESCAPED
    }

    /// A slot of a published cell of `brick` holding `mask`. A slot still
    /// being written by another thread is not seen: it may end up holding
    /// the same mask as one found here, which costs a slot, not correctness.
    fn find(&self, brick: u32, mask: &[u64]) -> Option<usize> {
        let mut seen = 0u64;
        for (k, w) in self.heap.words(brick, CELLS / 16).iter().enumerate() {
            let v = w.load(Ordering::Acquire);
            // A bit per cell at least FIRST_ID (2): bit 1, 2 or 3 of its nibble.
            let mut published = (v | v >> 1 | v >> 2) & 0x2222_2222_2222_2222;
            while published != 0 {
                let i = published.trailing_zeros() as usize / 4;
                published &= published - 1;
                let c = ((v >> (4 * i)) & 15) as u8;
                seen |= 1 << self.slot_of(brick, k * 16 + i, c);
            }
        }
        while seen != 0 {
            let s = seen.trailing_zeros() as usize;
            seen &= seen - 1;
            let held = self.mask(self.slot(brick, s, false));
            if held
                .iter()
                .zip(mask)
                .all(|(a, &b)| a.load(Ordering::Relaxed) == b)
            {
                return Some(s);
            }
        }
        None
    }

    /// Every computed cell of `tree`: its lattice point and mask handle.
    pub(super) fn computed(&self, tree: &Tree, out: &mut Vec<([u32; 3], u32)>) {
        self.walk(tree.root, tree.depth - 1, [0; 3], out);
    }

    fn walk(&self, node: u32, level: u32, base: [u32; 3], out: &mut Vec<([u32; 3], u32)>) {
        let side = 1u32 << FAN_BITS;
        for slot in 0..FAN as u32 {
            let child = self.linked(node + slot / 2, slot % 2);
            if child == 0 {
                continue;
            }
            let shift = BRICK_BITS + FAN_BITS * level;
            let c = [
                base[0] | ((slot % side) << shift),
                base[1] | (((slot / side) % side) << shift),
                base[2] | ((slot / (side * side)) << shift),
            ];
            if level > 0 {
                self.walk(child, level - 1, c, out);
                continue;
            }
            let bside = 1u32 << BRICK_BITS;
            for j in 0..CELLS {
                let v = self.cell(child, j).load();
                if v >= FIRST_ID {
                    let i = j as u32;
                    let at = [
                        c[0] | (i % bside),
                        c[1] | ((i / bside) % bside),
                        c[2] | (i / (bside * bside)),
                    ];
                    out.push((at, self.handle(child, j, v)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn segments_tile_the_heap() {
        let mut expect = (0, 0);
        for at in 0..SEGMENT0 * 200 {
            let got = segment_of(at);
            if got.0 != expect.0 {
                assert_eq!(
                    expect.1,
                    segment_len(expect.0),
                    "segment {} not full",
                    expect.0
                );
                expect = (expect.0 + 1, 0);
            }
            assert_eq!(got, expect, "word {at}");
            expect.1 += 1;
        }
        // The last segment reaches past the 32-bit offsets.
        let (s, _) = segment_of(u32::MAX as usize);
        assert!(s < SEGMENTS, "{s}");
    }

    /// One brick, every cell with its own mask of 130 lights (three words),
    /// then a brick whose cells share a few: equal masks share a slot,
    /// escaped slots and every overflow block round-trip.
    #[test]
    fn palettes_hold_every_cell_and_share_equal_masks() {
        let store = Store::new(130, 0);
        let mut tree = Tree::new(64);
        store.plant(&mut tree);
        let mask = |i: u64| vec![i.wrapping_mul(0x9e37_79b9), i % 7, i];
        let b = store.brick(&tree, [0, 0, 0]);
        for j in 0..CELLS {
            let cell = store.cell(b, j);
            assert!(cell.claim());
            assert!(!cell.claim(), "claimed twice");
            let v = store.put(b, j, &mask(j as u64));
            cell.publish(v);
            assert_eq!(cell.load(), v);
            assert_eq!(v == ESCAPED, j >= DIRECT, "cell {j}");
        }
        for j in 0..CELLS {
            let h = store.handle(b, j, store.cell(b, j).load());
            let got: Vec<u64> = store
                .mask(h)
                .iter()
                .map(|w| w.load(Ordering::Relaxed))
                .collect();
            assert_eq!(got, mask(j as u64), "cell {j}");
        }
        assert_eq!(store.counts().masks, CELLS);
        assert_eq!(
            store.counts().blocks,
            BLOCK_CAPS.len() + 1,
            "blocks and the wide table"
        );
        // Another brick: 3 distinct masks over its cells.
        let b2 = store.brick(&tree, [4, 0, 0]);
        assert_ne!(b, b2);
        assert_eq!(store.brick(&tree, [5, 1, 2]), b2, "same brick");
        for j in 0..CELLS {
            assert!(
                store
                    .cell(b2, j)
                    .fill(store.put(b2, j, &mask(j as u64 % 3)))
            );
        }
        assert_eq!(store.counts().masks, CELLS + 3);
        let handles: std::collections::HashSet<u32> = (0..CELLS)
            .map(|j| store.handle(b2, j, store.cell(b2, j).load()))
            .collect();
        assert_eq!(handles.len(), 3);
        let mut all = Vec::new();
        store.computed(&tree, &mut all);
        assert_eq!(all.len(), 2 * CELLS);
        assert!(all.contains(&(
            [7, 3, 3],
            store.handle(b2, CELLS - 1, store.cell(b2, CELLS - 1).load())
        )));
    }
}
