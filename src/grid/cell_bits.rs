//! [`CellBits`]: one bit per grid cell by flat index (traversable, passable, the world's free
//! cells, the coverage reference in the map: 1 bit where a `bool` takes 8, 0.6 MB instead of
//! 4.9 MB on the 4.9 million cells of `ipa_office_g`), and [`CellSet`], what the path search
//! and the flood fill read of the cells they may enter: a [`CellBits`] or a `[bool]`.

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

    /// The cells `flat` with `cells[flat]` in the set, over `cells.len()` cells.
    pub fn from_bools(cells: &[bool]) -> Self {
        let mut words = vec![0u64; cells.len().div_ceil(64)];
        for (word, chunk) in words.iter_mut().zip(cells.chunks(64)) {
            *word = chunk.iter().enumerate().fold(0, |acc, (bit, &member)| acc | u64::from(member) << bit);
        }
        Self { words, len: cells.len() }
    }

    /// How many cells are in the set.
    pub fn count_ones(&self) -> usize {
        self.words.iter().map(|w| w.count_ones() as usize).sum()
    }

    /// The cells in the set, ascending.
    pub fn ones(&self) -> impl Iterator<Item = u32> + '_ {
        super::set_bits(&self.words)
    }

    /// The bits as 64-bit words: bit `flat % 64` of word `flat / 64` is cell `flat` (the bits
    /// past the last cell are 0).
    pub fn words(&self) -> &[u64] {
        &self.words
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
    fn from_bools_holds_the_same_cells_as_setting_them_one_by_one() {
        for len in [0, 1, 63, 64, 65, 130] {
            let cells: Vec<bool> = (0..len).map(|f| f % 3 == 0 || f == 64).collect();
            let mut by_set = CellBits::new(len);
            for (flat, &member) in cells.iter().enumerate() {
                by_set.set(flat, member);
            }
            let bits = CellBits::from_bools(&cells);
            assert_eq!(bits, by_set, "{len} cells");
            assert_eq!(bits.to_bools(), cells);
            assert_eq!(bits.count_ones(), cells.iter().filter(|&&m| m).count());
            let ones: Vec<u32> = (0..len as u32).filter(|&f| cells[f as usize]).collect();
            assert_eq!(bits.ones().collect::<Vec<_>>(), ones);
            assert_eq!(bits.words().len(), len.div_ceil(64));
        }
    }

    #[test]
    fn every_cell_set_says_how_many_cells_it_is_over() {
        let five = [true, false, false, true, false];
        assert_eq!(CellSet::cell_count(five.as_slice()), 5, "a slice");
        assert_eq!(CellSet::cell_count(&five.to_vec()), 5, "a vector");
        assert_eq!(CellSet::cell_count(&five), 5, "an array");
        assert_eq!(CellSet::cell_count(&CellBits::new(130)), 130, "bits");
        assert_eq!(CellSet::cell_count([true; 0].as_slice()), 0, "an empty slice");
        let (empty, one) = (CellBits::new(0), CellBits::new(1));
        assert!(empty.is_empty() && CellSet::cell_count(&empty) == 0);
        assert!(!one.is_empty() && one.len() == 1);
    }

    #[test]
    fn reading_just_past_the_cells_is_not_in_the_set_even_on_a_word_boundary() {
        // 64 cells fill exactly one word: cell 64 has no word at all.
        let full = CellBits::from_bools(&[true; 64]);
        assert!(full.get(63) && !full.get(64) && !full.get(65));
        let mut partial = CellBits::new(70);
        partial.set(69, true);
        assert!(partial.get(69) && !partial.get(70));
    }

    #[test]
    #[should_panic(expected = "outside")]
    fn writing_outside_the_cells_panics() {
        CellBits::new(10).set(10, true);
    }
}
