//! [`CellBits`]: one bit per grid cell by flat index (traversable, passable: 1 bit where a `bool`
//! takes 8, 0.6 MB instead of 4.9 MB on the 4.9 million cells of `ipa_office_g`), and
//! [`CellSet`], what the path search and the flood fill read of the cells they may enter: a
//! [`CellBits`] or a `[bool]`.

/// A set of cells by flat index, as the searches read it.
pub trait CellSet {
    /// How many cells the set is over (members or not).
    fn cell_count(&self) -> usize;
    /// Whether `flat` is in the set; panics outside the cells, as slice indexing does.
    fn includes(&self, flat: usize) -> bool;
}

impl CellSet for [bool] {
    fn cell_count(&self) -> usize {
        self.len()
    }

    #[inline(always)]
    fn includes(&self, flat: usize) -> bool {
        self[flat]
    }
}

impl CellSet for Vec<bool> {
    fn cell_count(&self) -> usize {
        self.len()
    }

    #[inline(always)]
    fn includes(&self, flat: usize) -> bool {
        self[flat]
    }
}

impl<const N: usize> CellSet for [bool; N] {
    fn cell_count(&self) -> usize {
        N
    }

    #[inline(always)]
    fn includes(&self, flat: usize) -> bool {
        self[flat]
    }
}

/// `len` cells, each in the set or not, one bit each.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct CellBits {
    words: Vec<u64>,
    len: usize,
}

impl CellBits {
    /// `len` cells, none in the set.
    pub fn new(len: usize) -> Self {
        Self { words: vec![0; len.div_ceil(64)], len }
    }

    /// Every cell out of the set, over `len` cells (the buffer reused).
    pub fn reset(&mut self, len: usize) {
        self.words.clear();
        self.words.resize(len.div_ceil(64), 0);
        self.len = len;
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether cell `flat` is in the set (`false` outside the cells).
    #[inline]
    pub fn get(&self, flat: usize) -> bool {
        flat < self.len && self.words[flat >> 6] >> (flat & 63) & 1 == 1
    }

    /// Puts cell `flat` in the set or takes it out. Panics outside the cells.
    #[inline]
    pub fn set(&mut self, flat: usize, member: bool) {
        assert!(flat < self.len, "cell {flat} outside {} cells", self.len);
        let bit = 1u64 << (flat & 63);
        if member {
            self.words[flat >> 6] |= bit;
        } else {
            self.words[flat >> 6] &= !bit;
        }
    }

    /// Makes this set equal to `other` (the buffer reused).
    pub fn copy_from(&mut self, other: &CellBits) {
        self.words.clone_from(&other.words);
        self.len = other.len;
    }

    /// One `bool` per cell.
    pub fn to_bools(&self) -> Vec<bool> {
        (0..self.len).map(|flat| self.get(flat)).collect()
    }
}

impl CellSet for CellBits {
    fn cell_count(&self) -> usize {
        self.len
    }

    #[inline(always)]
    fn includes(&self, flat: usize) -> bool {
        assert!(flat < self.len, "cell {flat} outside {} cells", self.len);
        self.words[flat >> 6] >> (flat & 63) & 1 == 1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bits_read_back_what_was_written_and_compare_by_content() {
        let mut bits = CellBits::new(130);
        for flat in [0, 63, 64, 129] {
            bits.set(flat, true);
        }
        bits.set(63, false);
        let expected: Vec<bool> = (0..130).map(|f| f == 0 || f == 64 || f == 129).collect();
        assert_eq!(bits.to_bools(), expected);
        assert!(!bits.get(130), "outside the cells: not in the set");
        assert_eq!((0..130).filter(|&f| bits.includes(f)).count(), 3);
        let mut copy = CellBits::new(5);
        copy.copy_from(&bits);
        assert_eq!(copy, bits);
        copy.reset(130);
        assert_eq!(copy, CellBits::new(130));
        assert!(CellSet::includes(expected.as_slice(), 64) && !CellSet::includes(expected.as_slice(), 63));
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn writing_outside_the_cells_panics() {
        CellBits::new(10).set(10, true);
    }
}
