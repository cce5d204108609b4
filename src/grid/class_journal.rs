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

/// What [`super::ReflectionGrid::take_class_changes`] hands over.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[must_use]
pub enum ClassChanges {
    /// The grid keeps no journal: nothing is known of what changed.
    NotJournaled,
    /// The cells noted, each once, are in the output.
    Listed,
    /// More cells than the journal's limit were noted (a rebase, most likely): any cell may have
    /// changed, the output is empty, and what is derived from the classes is recomputed whole.
    Overflowed,
}

/// The noted cells, each once, in the order first noted, up to a limit past which the journal
/// only says that it overflowed: a consumer that recomputes everything past some number of
/// changes has no use for a longer list, and the list of a rebase would otherwise hold every
/// observed cell (4 bytes each: 17 MB on the 4.9 million cells of `ipa_office_g`).
#[derive(Debug, Clone, Default)]
pub(crate) struct ClassJournal {
    /// One bit per cell: noted since the last [`Self::take`].
    marks: Vec<u64>,
    cells: Vec<u32>,
    /// The most cells listed; one more and the journal overflows.
    limit_cells: usize,
    overflowed: bool,
}

impl ClassJournal {
    /// A journal for a grid of `len` cells that lists up to `limit_cells` of them, with nothing
    /// noted.
    pub(crate) fn new(len: usize, limit_cells: usize) -> Self {
        Self { marks: vec![0; len.div_ceil(64)], cells: Vec::new(), limit_cells, overflowed: false }
    }

    /// Notes in-grid cell `flat` (once until the next [`Self::take`]).
    #[inline(always)]
    pub(crate) fn note(&mut self, flat: usize) {
        if self.overflowed {
            return;
        }
        let (word, bit) = (&mut self.marks[flat >> 6], 1u64 << (flat & 63));
        if *word & bit == 0 {
            *word |= bit;
            if self.cells.len() < self.limit_cells {
                self.cells.push(flat as u32);
            } else {
                self.overflow();
            }
        }
    }

    #[cold]
    #[inline(never)]
    fn overflow(&mut self) {
        self.overflowed = true;
        self.cells = Vec::new();
    }

    /// Moves the noted cells into `out` (replacing what it held) and empties the journal.
    pub(crate) fn take(&mut self, out: &mut Vec<u32>) -> ClassChanges {
        out.clear();
        if std::mem::take(&mut self.overflowed) {
            self.marks.fill(0);
            return ClassChanges::Overflowed;
        }
        for &flat in &self.cells {
            self.marks[flat as usize >> 6] = 0;
        }
        std::mem::swap(out, &mut self.cells);
        ClassChanges::Listed
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn notes_each_cell_once_in_first_noted_order_and_empties_on_take() {
        let mut journal = ClassJournal::new(200, 200);
        for flat in [130, 5, 130, 64, 5, 199, 0, 63] {
            journal.note(flat);
        }
        let mut out = vec![7, 7];
        assert_eq!(journal.take(&mut out), ClassChanges::Listed);
        assert_eq!(out, vec![130, 5, 64, 199, 0, 63]);
        assert_eq!(journal.take(&mut out), ClassChanges::Listed);
        assert!(out.is_empty());
        journal.note(130);
        journal.note(131);
        assert_eq!(journal.take(&mut out), ClassChanges::Listed);
        assert_eq!(out, vec![130, 131], "marks of a word are cleared whole, and set again");
    }

    #[test]
    fn past_its_limit_the_journal_overflows_and_starts_afresh_after_take() {
        let mut journal = ClassJournal::new(200, 3);
        for flat in [10, 11, 10, 12] {
            journal.note(flat);
        }
        let mut out = vec![7];
        assert_eq!(journal.take(&mut out), ClassChanges::Listed, "three distinct cells fit");
        assert_eq!(out, vec![10, 11, 12]);
        for flat in [20, 21, 22, 23, 24] {
            journal.note(flat);
        }
        assert_eq!(journal.take(&mut out), ClassChanges::Overflowed);
        assert!(out.is_empty());
        assert!(journal.cells.capacity() == 0, "the list is freed when it overflows");
        // The marks were cleared: the cells of the overflowed round are noted again.
        for flat in [20, 24] {
            journal.note(flat);
        }
        assert_eq!(journal.take(&mut out), ClassChanges::Listed);
        assert_eq!(out, vec![20, 24]);
    }
}
