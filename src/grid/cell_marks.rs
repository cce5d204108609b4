//! One bit per map cell, stamped with the revision it was marked for: a set of cells that a new
//! revision empties. A `u32` revision per cell did the same at 32 times the memory (20 MB on a
//! 4.7-million-cell map against 0.6 MB).

/// Cells marked for one revision (for example the corridor around the explorer's current path).
/// Starts as every cell marked for revision 0.
#[derive(Debug, Clone)]
pub struct CellMarks {
    bits: Vec<u64>,
    len: usize,
    revision: u32,
}

impl CellMarks {
    /// `len` cells, all marked for revision 0.
    pub fn new(len: usize) -> Self {
        Self { bits: vec![u64::MAX; len.div_ceil(64)], len, revision: 0 }
    }

    /// Marks cell `flat` for `revision`; marks for an earlier revision are dropped first.
    pub fn mark(&mut self, flat: usize, revision: u32) {
        if revision != self.revision {
            self.bits.fill(0);
            self.revision = revision;
        }
        if flat < self.len {
            self.bits[flat / 64] |= 1 << (flat % 64);
        }
    }

    /// Whether cell `flat` is marked for `revision` (false beyond the cells).
    pub fn is_marked(&self, flat: usize, revision: u32) -> bool {
        revision == self.revision && flat < self.len && self.bits[flat / 64] & (1 << (flat % 64)) != 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_new_revision_empties_the_set_and_the_old_one_matches_nothing() {
        let mut m = CellMarks::new(130);
        assert!(m.is_marked(0, 0) && m.is_marked(129, 0), "every cell starts marked for revision 0");
        assert!(!m.is_marked(130, 0), "beyond the cells");
        m.mark(70, 1);
        m.mark(3, 1);
        assert!(m.is_marked(70, 1) && m.is_marked(3, 1));
        assert!(!m.is_marked(4, 1) && !m.is_marked(0, 1));
        assert!(!m.is_marked(70, 0), "revision 0's marks are gone");
        m.mark(5, 2);
        assert!(m.is_marked(5, 2) && !m.is_marked(70, 2) && !m.is_marked(5, 1));
    }

    #[test]
    fn marking_beyond_the_cells_marks_nothing_even_at_a_word_boundary() {
        // 128 cells fill two words exactly: cell 128 would index a third.
        let mut m = CellMarks::new(128);
        m.mark(128, 1);
        m.mark(1000, 1);
        assert!((0..130).all(|i| !m.is_marked(i, 1)), "nothing marked");
        m.mark(127, 1);
        assert!(m.is_marked(127, 1) && !m.is_marked(128, 1));
    }
}
