//! [`CellCounts`], one cell's beam counts, and [`CountCells`], the reflection grid's store of
//! them: two 16-bit counts per cell, and the rare cell past them kept whole on the side.

use super::ChunkedCells;
use crate::grid::UNKNOWN_PROBABILITY;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::ops::Range;

/// Beam counts of one cell. Both counts saturate at `u32::MAX`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct CellCounts {
    /// Beams reflected in this cell.
    pub hits: u32,
    /// Beams that passed through this cell without being reflected.
    pub misses: u32,
}

impl CellCounts {
    /// No beam has touched the cell.
    pub fn is_unknown(self) -> bool {
        self.hits == 0 && self.misses == 0
    }

    /// `hits / (hits + misses)`, or [`UNKNOWN_PROBABILITY`] when the cell is unknown.
    pub fn probability(self) -> f32 {
        if self.is_unknown() {
            UNKNOWN_PROBABILITY
        } else {
            let hits = f64::from(self.hits);
            (hits / (hits + f64::from(self.misses))) as f32
        }
    }
}

/// One cell's counts as stored: both below [`PackedCounts::SPILLED`]'s `u16::MAX`, or that mark
/// for a cell whose counts are in [`CountCells`]'s side table.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
struct PackedCounts {
    hits: u16,
    misses: u16,
}

impl PackedCounts {
    /// A cell kept in the side table (either count at `u16::MAX` or more).
    const SPILLED: PackedCounts = PackedCounts { hits: u16::MAX, misses: u16::MAX };

    /// `counts` inline, or `None` if a count does not fit below `u16::MAX`.
    #[inline(always)]
    fn pack(counts: CellCounts) -> Option<PackedCounts> {
        let (hits, misses) = (u16::try_from(counts.hits).ok()?, u16::try_from(counts.misses).ok()?);
        (hits < u16::MAX && misses < u16::MAX).then_some(PackedCounts { hits, misses })
    }

    #[inline(always)]
    fn unpack(self) -> CellCounts {
        CellCounts { hits: u32::from(self.hits), misses: u32::from(self.misses) }
    }
}

/// [`CellCounts`] over the cells of a grid, by flat index, in [`ChunkedCells`] (cells no beam has
/// reached take no memory), four bytes per allocated cell instead of eight: a cell with both counts
/// below 65,535 holds them as 16-bit integers, and a cell with more (a wall the robot has looked
/// at for an hour) is marked and kept whole in a side table. Every count is exact, as with 32-bit
/// cells, so a retracted beam still leaves no trace. A cell is spilled exactly while one of its
/// counts is at 65,535 or more, so two stores with the same counts are equal field by field.
#[derive(Debug, Clone, PartialEq)]
pub struct CountCells {
    packed: ChunkedCells<PackedCounts>,
    spilled: BTreeMap<u32, CellCounts>,
}

impl CountCells {
    /// `len` unknown cells.
    pub fn new(len: usize) -> Self {
        Self { packed: ChunkedCells::new(len, PackedCounts::default()), spilled: BTreeMap::new() }
    }

    /// How many cells.
    pub fn len(&self) -> usize {
        self.packed.len()
    }

    pub fn is_empty(&self) -> bool {
        self.packed.is_empty()
    }

    /// The counts of cell `flat`, or `None` outside the cells.
    #[inline]
    pub fn get(&self, flat: usize) -> Option<CellCounts> {
        self.packed.get(flat).map(|p| self.unpack_at(flat, p))
    }

    /// The counts of cell `flat`. Panics outside the cells, as slice indexing does.
    #[inline]
    pub fn at(&self, flat: usize) -> CellCounts {
        self.unpack_at(flat, self.packed[flat])
    }

    #[inline(always)]
    fn unpack_at(&self, flat: usize, p: PackedCounts) -> CellCounts {
        if p == PackedCounts::SPILLED { self.spilled_at(flat) } else { p.unpack() }
    }

    #[cold]
    fn spilled_at(&self, flat: usize) -> CellCounts {
        // Every spilled mark has its entry (see `put`).
        self.spilled.get(&(flat as u32)).copied().unwrap_or_default()
    }

    /// Sets the counts of cell `flat`; writing unknown counts into an unallocated chunk
    /// allocates nothing. Panics outside the cells.
    #[inline]
    pub fn set(&mut self, flat: usize, counts: CellCounts) {
        match PackedCounts::pack(counts) {
            Some(p) => {
                if self.packed.get(flat) == Some(PackedCounts::SPILLED) {
                    self.spilled.remove(&(flat as u32));
                }
                self.packed.set(flat, p);
            }
            None => self.spill(flat, counts),
        }
    }

    #[cold]
    #[inline(never)]
    fn spill(&mut self, flat: usize, counts: CellCounts) {
        self.packed.set(flat, PackedCounts::SPILLED);
        self.spilled.insert(flat as u32, counts);
    }

    /// Changes the counts of in-grid cell `flat` by `f` (one more or one fewer beam) and returns
    /// them as they were and as they are. Panics outside the cells.
    #[inline(always)]
    pub fn update(&mut self, flat: usize, f: impl FnOnce(&mut CellCounts)) -> (CellCounts, CellCounts) {
        let slot = &mut self.packed[flat];
        if *slot != PackedCounts::SPILLED {
            let old = slot.unpack();
            let mut new = old;
            f(&mut new);
            if let Some(p) = PackedCounts::pack(new) {
                *slot = p;
                return (old, new);
            }
            self.spill(flat, new);
            return (old, new);
        }
        let old = self.spilled_at(flat);
        let mut new = old;
        f(&mut new);
        self.set(flat, new);
        (old, new)
    }

    /// Every cell unknown, the chunks kept (for cells about to be written again).
    pub fn fill_allocated(&mut self) {
        self.packed.fill_allocated();
        self.spilled.clear();
    }

    /// Every cell's counts, in flat order.
    pub fn iter(&self) -> impl Iterator<Item = CellCounts> + '_ {
        self.packed.iter().enumerate().map(|(flat, &p)| self.unpack_at(flat, p))
    }

    /// The counts of cells `range`, in flat order. Panics if the range is not inside the cells.
    pub fn range(&self, range: Range<usize>) -> impl Iterator<Item = CellCounts> + '_ {
        let start = range.start;
        self.packed.range(range).enumerate().map(move |(i, &p)| self.unpack_at(start + i, p))
    }

    /// Every cell's counts as one dense vector (what a map snapshot sends).
    pub fn to_vec(&self) -> Vec<CellCounts> {
        self.iter().collect()
    }

    /// Chunks of cells allocated so far.
    pub fn allocated_chunks(&self) -> usize {
        self.packed.allocated_chunks()
    }

    /// Bytes held on the heap (the chunks, their index and the side table's entries).
    pub fn heap_bytes(&self) -> usize {
        self.packed.heap_bytes() + self.spilled.len() * (size_of::<u32>() + size_of::<CellCounts>())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The counts a plain vector of 32-bit counts holds after the same operations.
    fn check(store: &CountCells, reference: &[CellCounts]) {
        assert_eq!(store.to_vec(), reference);
        for (flat, &c) in reference.iter().enumerate() {
            assert_eq!(store.get(flat), Some(c));
            assert_eq!(store.at(flat), c);
        }
        assert_eq!(store.range(1..reference.len()).collect::<Vec<_>>(), reference[1..]);
        assert_eq!(store.get(reference.len()), None);
    }

    #[test]
    fn counts_past_sixteen_bits_are_kept_exactly_and_come_back_inline() {
        let n = 200;
        let mut store = CountCells::new(n);
        let mut reference = vec![CellCounts::default(); n];
        // Up past 65,535 misses one beam at a time, then back down.
        for _ in 0..65_540 {
            let (old, new) = store.update(130, |c| c.misses += 1);
            assert_eq!(new.misses, old.misses + 1);
        }
        reference[130].misses = 65_540;
        check(&store, &reference);
        assert_eq!(store.spilled.len(), 1);
        for _ in 0..10 {
            store.update(130, |c| c.misses -= 1);
        }
        reference[130].misses = 65_530;
        check(&store, &reference);
        assert!(store.spilled.is_empty(), "back below the mark: inline again");
        // Exactly u16::MAX does not fit inline (it is the mark).
        store.set(7, CellCounts { hits: u32::from(u16::MAX), misses: 3 });
        store.set(8, CellCounts { hits: u32::MAX, misses: u32::MAX - 1 });
        reference[7] = CellCounts { hits: u32::from(u16::MAX), misses: 3 };
        reference[8] = CellCounts { hits: u32::MAX, misses: u32::MAX - 1 };
        check(&store, &reference);
        assert!(store.spilled.contains_key(&7) && store.spilled.contains_key(&8), "{:?}", store.spilled);
        store.set(9, CellCounts { hits: 3, misses: u32::from(u16::MAX) });
        reference[9] = CellCounts { hits: 3, misses: u32::from(u16::MAX) };
        assert!(store.spilled.contains_key(&9), "either count at the mark spills");
        check(&store, &reference);
        // The same counts reached another way compare equal.
        let mut other = CountCells::new(n);
        for (flat, &c) in reference.iter().enumerate() {
            other.set(flat, c);
        }
        assert_eq!(other, store);
        store.fill_allocated();
        check(&store, &vec![CellCounts::default(); n]);
        assert!(store.spilled.is_empty());
    }

    #[test]
    fn its_size_and_heap_are_the_cells_chunks_and_twelve_bytes_per_spilled_cell() {
        assert_eq!((CountCells::new(0).len(), CountCells::new(0).is_empty()), (0, true));
        let mut store = CountCells::new(1_000);
        assert_eq!((store.len(), store.is_empty()), (1_000, false));
        // The same chunks, written with the same packed values, hold the same heap.
        let mut chunks = ChunkedCells::new(1_000, PackedCounts::default());
        store.set(3, CellCounts { hits: 1, misses: 2 });
        chunks.set(3, PackedCounts { hits: 1, misses: 2 });
        assert!(chunks.heap_bytes() > 1);
        assert_eq!(store.heap_bytes(), chunks.heap_bytes());
        // Each spilled cell adds its side-table entry: a 4-byte key and 8 bytes of counts.
        store.set(900, CellCounts { hits: 70_000, misses: 0 });
        store.set(901, CellCounts { hits: 0, misses: u32::MAX });
        chunks.set(900, PackedCounts::SPILLED);
        chunks.set(901, PackedCounts::SPILLED);
        assert_eq!(store.heap_bytes(), chunks.heap_bytes() + 2 * 12);
    }

    #[test]
    fn unknown_cells_allocate_nothing() {
        let mut store = CountCells::new(10_000);
        store.set(5_000, CellCounts::default());
        assert_eq!(store.allocated_chunks(), 0);
        store.set(5_000, CellCounts { hits: 1, misses: 0 });
        assert_eq!(store.allocated_chunks(), 1);
    }
}
