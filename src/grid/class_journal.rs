//! [`ClassJournal`]: the cells of a [`super::ReflectionGrid`] whose class may have changed since
//! the journal was last taken, so that the map products derived from the classes (traversability,
//! frontiers) can be updated where the map changed instead of over the whole map (issue 16).
//!
//! A cell's *class* is what the planner reads from its counts: unknown, or known with a
//! reflection probability on one side of a threshold (the traversability's `p_free`). The grid
//! notes a cell when it turns known or unknown, when it gains or loses a hit, and when it gains
//! or loses a miss while it holds hits; a miss on a cell without hits leaves its probability at 0
//! and is not noted. That is the great majority of a scan's cells (free space crossed again), so
//! the journal costs one test on them.

/// The noted cells, each once, in the order first noted.
#[derive(Debug, Clone, Default)]
pub(crate) struct ClassJournal {
    /// One bit per cell: noted since the last [`Self::take`].
    marks: Vec<u64>,
    cells: Vec<u32>,
}

impl ClassJournal {
    /// A journal for a grid of `len` cells, with nothing noted.
    pub(crate) fn new(len: usize) -> Self {
        Self { marks: vec![0; len.div_ceil(64)], cells: Vec::new() }
    }

    /// Notes in-grid cell `flat` (once until the next [`Self::take`]).
    #[inline(always)]
    pub(crate) fn note(&mut self, flat: usize) {
        let (word, bit) = (&mut self.marks[flat >> 6], 1u64 << (flat & 63));
        if *word & bit == 0 {
            *word |= bit;
            self.cells.push(flat as u32);
        }
    }

    /// Moves the noted cells into `out` (replacing what it held) and empties the journal.
    pub(crate) fn take(&mut self, out: &mut Vec<u32>) {
        for &flat in &self.cells {
            self.marks[flat as usize >> 6] = 0;
        }
        out.clear();
        std::mem::swap(out, &mut self.cells);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notes_each_cell_once_in_first_noted_order_and_empties_on_take() {
        let mut journal = ClassJournal::new(200);
        for flat in [130, 5, 130, 64, 5, 199, 0, 63] {
            journal.note(flat);
        }
        let mut out = vec![7, 7];
        journal.take(&mut out);
        assert_eq!(out, vec![130, 5, 64, 199, 0, 63]);
        journal.take(&mut out);
        assert!(out.is_empty());
        journal.note(130);
        journal.note(131);
        journal.take(&mut out);
        assert_eq!(out, vec![130, 131], "marks of a word are cleared whole, and set again");
    }
}
