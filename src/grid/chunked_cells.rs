//! [`ChunkedCells`]: one value per grid cell by flat index, stored in chunks of [`CHUNK_CELLS`]
//! consecutive cells that are allocated when first written. A chunk never written reads as the
//! container's fill value, so a map whose robot has seen a quarter of its cells holds about a
//! quarter of the values (measured on `ipa_office_g`: 24 % of its cells observed, 28 % of its
//! 64-cell chunks touched), and reads cost one extra, cache-resident load.

use std::ops::{Index, IndexMut, Range};

/// Cells per chunk: a power of two, so that a flat index splits into chunk and offset by a shift
/// and a mask. Measured on the final map of `ipa_office_g` (SLAM, closest-rr, seed 1), the
/// fraction of chunks touched against their length: 16 cells 26 %, 64 cells 28 %, 256 cells 37 %;
/// 64 keeps most of the saving with an index of 4 bytes per 64 cells.
pub const CHUNK_CELLS: usize = 1 << CHUNK_SHIFT;
const CHUNK_SHIFT: u32 = 6;
const CHUNK_MASK: usize = CHUNK_CELLS - 1;
/// The chunks of the first allocation.
const MIN_CHUNKS_ALLOCATED: usize = 16;
/// `chunk_of` entry of a chunk not allocated.
const UNALLOCATED: u32 = u32::MAX;

/// `len` values by flat index, all `fill` until written; see the module docs.
#[derive(Debug, Clone)]
pub struct ChunkedCells<T> {
    len: usize,
    fill: T,
    /// One chunk of `fill` values: what an unallocated chunk reads as, as a slice.
    fill_chunk: Box<[T]>,
    /// Per chunk, its place in `values` (in chunks), or [`UNALLOCATED`].
    chunk_of: Vec<u32>,
    /// The allocated chunks, [`CHUNK_CELLS`] values each: in flat order as of the buffer's last
    /// growth, then in the order they were allocated.
    values: Vec<T>,
}

impl<T: Copy> ChunkedCells<T> {
    /// `len` cells, all `fill`, none allocated.
    pub fn new(len: usize, fill: T) -> Self {
        Self {
            len,
            fill,
            fill_chunk: vec![fill; CHUNK_CELLS].into_boxed_slice(),
            chunk_of: vec![UNALLOCATED; len.div_ceil(CHUNK_CELLS)],
            values: Vec::new(),
        }
    }

    /// How many cells (allocated or not).
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// How many chunks hold their own values.
    pub fn allocated_chunks(&self) -> usize {
        self.values.len() / CHUNK_CELLS
    }

    /// The value of cell `flat`, or `None` outside the cells.
    #[inline]
    pub fn get(&self, flat: usize) -> Option<T> {
        (flat < self.len).then(|| self[flat])
    }

    /// The value of cell `flat` to write, its chunk allocated if it was not; `None` outside the
    /// cells (nothing is allocated then).
    #[inline]
    pub fn get_mut(&mut self, flat: usize) -> Option<&mut T> {
        (flat < self.len).then(|| &mut self[flat])
    }

    /// Sets cell `flat` to `value`; writing the fill value into an unallocated chunk allocates
    /// nothing. Panics outside the cells, as slice indexing does.
    #[inline]
    pub fn set(&mut self, flat: usize, value: T)
    where
        T: PartialEq,
    {
        if flat >= self.len {
            outside(flat, self.len);
        }
        if self.chunk_of[flat >> CHUNK_SHIFT] == UNALLOCATED && value == self.fill {
            return;
        }
        self[flat] = value;
    }

    /// Every cell back to the fill value, the chunks kept (for cells about to be written again).
    pub fn fill_allocated(&mut self) {
        let fill = self.fill;
        self.values.fill(fill);
    }

    /// Every cell back to the fill value, every chunk freed.
    pub fn reset(&mut self) {
        self.chunk_of.fill(UNALLOCATED);
        self.values = Vec::new();
    }

    /// The cells of chunk `chunk` as a slice (the fill chunk if it is not allocated; the last
    /// chunk may be shorter).
    #[inline]
    fn chunk(&self, chunk: usize) -> &[T] {
        let start = chunk * CHUNK_CELLS;
        let len = CHUNK_CELLS.min(self.len - start);
        match self.chunk_of[chunk] {
            UNALLOCATED => &self.fill_chunk[..len],
            at => {
                let at = at as usize * CHUNK_CELLS;
                &self.values[at..at + len]
            }
        }
    }

    /// Every cell's value, in flat order.
    pub fn iter(&self) -> impl Iterator<Item = &T> + '_ {
        (0..self.chunk_of.len()).flat_map(move |c| self.chunk(c).iter())
    }

    /// The values of cells `range`, in flat order. Panics if the range is not inside the cells,
    /// as slice indexing does.
    pub fn range(&self, range: Range<usize>) -> impl Iterator<Item = &T> + '_ {
        assert!(
            range.start <= range.end && range.end <= self.len,
            "cells {range:?} outside {} cells",
            self.len
        );
        let (first, last) = (range.start >> CHUNK_SHIFT, range.end.div_ceil(CHUNK_CELLS));
        (first..last).flat_map(move |c| {
            let base = c * CHUNK_CELLS;
            let chunk = self.chunk(c);
            let lo = range.start.saturating_sub(base).min(chunk.len());
            let hi = (range.end - base).min(chunk.len());
            chunk[lo..hi].iter()
        })
    }

    /// Every cell's value as one dense vector (what a map snapshot sends).
    pub fn to_vec(&self) -> Vec<T> {
        let mut out = Vec::with_capacity(self.len);
        for c in 0..self.chunk_of.len() {
            out.extend_from_slice(self.chunk(c));
        }
        out
    }

    /// Bytes held on the heap (the index, the allocated chunks and the fill chunk).
    pub fn heap_bytes(&self) -> usize {
        self.chunk_of.capacity() * size_of::<u32>() + (self.values.capacity() + CHUNK_CELLS) * size_of::<T>()
    }
}

impl<T: Copy> Index<usize> for ChunkedCells<T> {
    type Output = T;

    /// Panics outside the cells, as slice indexing does.
    #[inline]
    fn index(&self, flat: usize) -> &T {
        if flat >= self.len {
            outside(flat, self.len);
        }
        match self.chunk_of[flat >> CHUNK_SHIFT] {
            UNALLOCATED => &self.fill,
            at => &self.values[(at as usize) << CHUNK_SHIFT | (flat & CHUNK_MASK)],
        }
    }
}

impl<T: Copy> IndexMut<usize> for ChunkedCells<T> {
    /// Allocates the cell's chunk if it was not. Panics outside the cells.
    #[inline]
    fn index_mut(&mut self, flat: usize) -> &mut T {
        if flat >= self.len {
            outside(flat, self.len);
        }
        let mut at = self.chunk_of[flat >> CHUNK_SHIFT];
        if at == UNALLOCATED {
            at = self.allocate(flat >> CHUNK_SHIFT);
        }
        &mut self.values[(at as usize) << CHUNK_SHIFT | (flat & CHUNK_MASK)]
    }
}

impl<T: Copy + PartialOrd> ChunkedCells<T> {
    /// Sets cell `flat` to `value` if that is less than its value, with one chunk lookup (what a
    /// shortest-path relaxation does); returns the value it replaced, or `None` if it kept its
    /// own (then nothing is allocated). Panics outside the cells, as slice indexing does.
    #[inline]
    pub fn lower_to(&mut self, flat: usize, value: T) -> Option<T> {
        if flat >= self.len {
            outside(flat, self.len);
        }
        let mut at = self.chunk_of[flat >> CHUNK_SHIFT];
        if at == UNALLOCATED {
            // Not less than the fill (also incomparable, a NaN): nothing to write.
            if value.partial_cmp(&self.fill) != Some(std::cmp::Ordering::Less) {
                return None;
            }
            at = self.allocate(flat >> CHUNK_SHIFT);
        }
        let slot = &mut self.values[(at as usize) << CHUNK_SHIFT | (flat & CHUNK_MASK)];
        (value < *slot).then(|| std::mem::replace(slot, value))
    }
}

impl<T: Copy> ChunkedCells<T> {
    /// Gives chunk `chunk` its own values (all fill), at the end of `values`; returns its place.
    /// When `values` is full, the chunks are first copied into a buffer half as large again in
    /// flat order (as the buffer would be copied anyway), so that scans in flat order mostly read
    /// memory in order and the prefetcher keeps up, as with a dense array. Growing by half, not
    /// by doubling, leaves at most a third of the buffer unused (on the grids of `ipa_office_g`,
    /// 8 bytes per cell: up to 8 MB each), for a third more copying.
    #[cold]
    #[inline(never)]
    fn allocate(&mut self, chunk: usize) -> u32 {
        if self.values.len() == self.values.capacity() {
            let chunks = self.values.len() / CHUNK_CELLS;
            let grown = (chunks + chunks / 2).max(MIN_CHUNKS_ALLOCATED).min(self.chunk_of.len());
            let mut values = Vec::with_capacity(grown * CHUNK_CELLS);
            for at in self.chunk_of.iter_mut().filter(|at| **at != UNALLOCATED) {
                let from = *at as usize * CHUNK_CELLS;
                *at = (values.len() / CHUNK_CELLS) as u32;
                values.extend_from_slice(&self.values[from..from + CHUNK_CELLS]);
            }
            self.values = values;
        }
        // At most len / 64 + 1 chunks, below 2^32 for grids of up to u32::MAX cells.
        let at = (self.values.len() / CHUNK_CELLS) as u32;
        self.chunk_of[chunk] = at;
        self.values.extend_from_slice(&self.fill_chunk);
        at
    }
}

/// The panic of an index outside the cells, as slice indexing panics (out of line: indexing is
/// on hot paths).
#[cold]
#[inline(never)]
#[track_caller]
fn outside(flat: usize, len: usize) -> ! {
    panic!("cell {flat} outside {len} cells")
}

impl<T: Copy + PartialEq> PartialEq for ChunkedCells<T> {
    /// Equal when every cell's value is, however they are allocated.
    fn eq(&self, other: &Self) -> bool {
        self.len == other.len && self.iter().eq(other.iter())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn reads_writes_and_ranges_match_a_dense_vector() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        // Lengths around chunk boundaries, the last chunk short or full.
        for len in [0, 1, 63, 64, 65, 200, 1000, 70 * CHUNK_CELLS + 5] {
            let mut dense = vec![9u16; len];
            let mut chunked = ChunkedCells::new(len, 9u16);
            for _ in 0..(len * 2) {
                let i = rng.random_range(0..len);
                let v = rng.random_range(0..20u16);
                let op = rng.random_range(0..3);
                match op {
                    0 => chunked[i] = v,
                    1 => chunked.set(i, v),
                    _ => *chunked.get_mut(i).unwrap() += 1,
                }
                match op {
                    2 => dense[i] += 1,
                    _ => dense[i] = v,
                }
            }
            assert_eq!(chunked.to_vec(), dense, "len {len}");
            assert!(chunked.iter().eq(dense.iter()), "len {len}");
            for i in 0..len {
                assert_eq!(chunked[i], dense[i]);
                assert_eq!(chunked.get(i), Some(dense[i]));
            }
            assert_eq!(chunked.get(len), None);
            for _ in 0..50 {
                let a = rng.random_range(0..=len);
                let b = rng.random_range(a..=len);
                assert!(chunked.range(a..b).eq(dense[a..b].iter()), "len {len} range {a}..{b}");
            }
            let mut fresh = ChunkedCells::new(len, 9u16);
            for (i, &v) in dense.iter().enumerate() {
                fresh.set(i, v);
            }
            assert_eq!(fresh, chunked, "equality ignores how cells are allocated");
            chunked.reset();
            assert!(chunked.iter().all(|&v| v == 9) && chunked.allocated_chunks() == 0);
        }
    }

    #[test]
    fn only_written_chunks_are_allocated_and_the_fill_value_allocates_none() {
        let mut cells = ChunkedCells::new(10 * CHUNK_CELLS, 0u32);
        cells.set(5, 0);
        assert_eq!(cells.allocated_chunks(), 0, "writing the fill value into a free chunk");
        assert_eq!(cells[3 * CHUNK_CELLS + 1], 0, "a read allocates nothing");
        assert_eq!(cells.allocated_chunks(), 0);
        cells[3 * CHUNK_CELLS + 1] = 4;
        cells.set(3 * CHUNK_CELLS + 2, 5);
        cells[7 * CHUNK_CELLS] = 1;
        assert_eq!(cells.allocated_chunks(), 2);
        assert_eq!(cells.iter().filter(|&&v| v != 0).count(), 3);
        assert_eq!(cells.get_mut(10 * CHUNK_CELLS), None, "outside the cells");
        assert_eq!(cells.allocated_chunks(), 2);
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn an_index_outside_the_cells_panics_as_a_slice_does() {
        let cells = ChunkedCells::new(70, 0u8);
        let _ = cells[70];
    }

    #[test]
    fn lowering_writes_only_smaller_values_and_allocates_only_then() {
        let mut cells = ChunkedCells::new(3 * CHUNK_CELLS, f32::INFINITY);
        assert_eq!(cells.lower_to(5, f32::INFINITY), None, "not less than the fill");
        assert_eq!(cells.allocated_chunks(), 0);
        assert_eq!(cells.lower_to(5, 2.0), Some(f32::INFINITY));
        assert_eq!(cells.lower_to(5, 3.0), None);
        assert_eq!(cells.lower_to(5, 2.0), None, "equal is not less");
        assert_eq!(cells.lower_to(5, 1.5), Some(2.0));
        assert_eq!((cells[5], cells[6], cells.allocated_chunks()), (1.5, f32::INFINITY, 1));
        assert_eq!(cells.lower_to(2 * CHUNK_CELLS, 0.0), Some(f32::INFINITY));
        assert_eq!(cells.allocated_chunks(), 2);
    }
}
