//! Sparse Cholesky factorisation `A = L Lᵀ` of a symmetric positive-definite matrix made of
//! dense 3×3 blocks (one block row and column per free pose of the pose graph), stored by block.
//!
//! It computes [`super::sparse_cholesky::SparseCholesky`]'s factor and solutions bit for bit
//! (checked by the tests), and so `nalgebra-sparse`'s: every entry receives the same updates in
//! the same order (column by column, left to right, as the left-looking algorithm gives them),
//! with the same operations (`x + l · (−f)`, `x / √d`). What differs is the bookkeeping: one row
//! index per block instead of one per scalar, one pass of a 3 × 3 kernel per pair of block
//! columns instead of three passes over scalar columns, and a symbolic phase over blocks (a
//! ninth of the entries). The README gives what this saves on a real trial's pose graph.
//!
//! Layout: a block is `[f64; 9]` in row-major order (`block[3 · row + column]`); column `K` of
//! `L` holds its diagonal block first (lower triangle used, the upper entries zero), then the
//! blocks of the rows below in ascending order.

/// Marks an elimination-tree root and an unset ancestor.
const NONE: usize = usize::MAX;

/// One 3 × 3 block, row-major.
pub(super) type Block = [f64; 9];

/// The symbolic factorisation of a block pattern, the factor's values and the numeric work
/// space, reused across factorisations of matrices with that pattern.
pub(super) struct BlockCholesky {
    /// Per block column of `A`, the offsets into `a_rows` of its blocks on and below the
    /// diagonal (sorted block rows, the diagonal first): the only ones read.
    a_offsets: Vec<usize>,
    a_rows: Vec<u32>,
    /// The pattern of `L` per block column (sorted block rows, the diagonal first) and its blocks.
    l_offsets: Vec<usize>,
    l_rows: Vec<u32>,
    l_blocks: Vec<Block>,
    /// The pattern of `Lᵀ`: per block row `K`, its block columns `J < K`, ascending.
    u_offsets: Vec<usize>,
    u_cols: Vec<u32>,
    /// Dense accumulator of the block column being factorised, by block row; zero between columns.
    work: Vec<Block>,
    /// Per block column `J` of `L`, the index of the block of the row the factorisation reached.
    next_block: Vec<usize>,
}

impl BlockCholesky {
    /// The symbolic factorisation of the symmetric pattern of `n` block columns: per column,
    /// its block rows (any order, both triangles or the lower one, the diagonal included or
    /// not; repeats are ignored). Panics if `n` is 2³² or more.
    pub(super) fn new(columns: &[Vec<u32>]) -> Self {
        let n = columns.len();
        assert!(u32::try_from(n).is_ok(), "{n} block columns: at most u32::MAX");
        // The lower pattern of A (rows ≥ column), sorted, with the diagonal; and per column k
        // the rows i < k of the symmetric pattern, for the elimination tree.
        let mut lower: Vec<Vec<u32>> = (0..n).map(|k| vec![k as u32]).collect();
        let mut upper: Vec<Vec<usize>> = vec![Vec::new(); n];
        for (k, rows) in columns.iter().enumerate() {
            for &r in rows {
                let r = r as usize;
                assert!(r < n, "block row {r} of a {n}-block pattern");
                let (hi, lo) = if r > k { (r, k) } else { (k, r) };
                if hi != lo {
                    lower[lo].push(hi as u32);
                    upper[hi].push(lo);
                }
            }
        }
        let mut a_offsets = Vec::with_capacity(n + 1);
        let mut a_rows = Vec::new();
        a_offsets.push(0);
        for rows in &mut lower {
            rows.sort_unstable();
            rows.dedup();
            a_rows.extend_from_slice(rows);
            a_offsets.push(a_rows.len());
        }
        let (u_offsets, u_cols) = row_patterns(n, |k| upper[k].iter().copied());
        // L's columns, the transpose plus the diagonal: rows ascending, the diagonal first.
        let mut l_offsets = vec![0usize; n + 1];
        for k in 0..n {
            l_offsets[k + 1] += 1;
        }
        for &j in &u_cols {
            l_offsets[j as usize + 1] += 1;
        }
        for j in 0..n {
            l_offsets[j + 1] += l_offsets[j];
        }
        let mut fill = l_offsets[..n].to_vec();
        let mut l_rows = vec![0u32; l_offsets[n]];
        for k in 0..n {
            for &j in &u_cols[u_offsets[k]..u_offsets[k + 1]] {
                l_rows[fill[j as usize]] = k as u32;
                fill[j as usize] += 1;
            }
            l_rows[fill[k]] = k as u32;
            fill[k] += 1;
        }
        Self {
            a_offsets,
            a_rows,
            l_blocks: vec![[0.0; 9]; l_rows.len()],
            l_offsets,
            l_rows,
            u_offsets,
            u_cols,
            work: vec![[0.0; 9]; n],
            next_block: vec![0; n],
        }
    }

    /// Block columns.
    pub(super) fn block_columns(&self) -> usize {
        self.work.len()
    }

    /// Blocks of `A` on and below the diagonal: [`Self::factor`]'s input.
    pub(super) fn lower_block_count(&self) -> usize {
        self.a_rows.len()
    }

    /// Where block column `column`'s blocks start in [`Self::factor`]'s input (its diagonal
    /// block is the first).
    pub(super) fn lower_offset(&self, column: usize) -> usize {
        self.a_offsets[column]
    }

    /// Per block column of `A`, its block rows on and below the diagonal, the diagonal first,
    /// ascending: the order of [`Self::factor`]'s `blocks`.
    pub(super) fn lower_pattern(&self, column: usize) -> &[u32] {
        &self.a_rows[self.a_offsets[column]..self.a_offsets[column + 1]]
    }

    /// Factorises the matrix whose lower blocks are `blocks`, in the order of
    /// [`Self::lower_pattern`] column by column (of a diagonal block only the lower triangle is
    /// read). Returns false if it is not positive definite.
    pub(super) fn factor(&mut self, blocks: &[Block]) -> bool {
        let n = self.work.len();
        assert_eq!(blocks.len(), self.a_rows.len(), "one block per lower pattern entry");
        // Column J's first block below its diagonal.
        for j in 0..n {
            self.next_block[j] = self.l_offsets[j] + 1;
        }
        for k in 0..n {
            let work = &mut self.work;
            for (&row, block) in self.a_rows[self.a_offsets[k]..self.a_offsets[k + 1]]
                .iter()
                .zip(&blocks[self.a_offsets[k]..self.a_offsets[k + 1]])
            {
                work[row as usize] = *block;
            }
            // Updates from the block columns J < K with a block in row K, in ascending order;
            // each entry takes the three scalar columns' updates in column order.
            for &j in &self.u_cols[self.u_offsets[k]..self.u_offsets[k + 1]] {
                let j = j as usize;
                let at = self.next_block[j];
                self.next_block[j] = at + 1;
                let end = self.l_offsets[j + 1];
                debug_assert_eq!(self.l_rows[at] as usize, k);
                let f = self.l_blocks[at];
                // The diagonal block of column K: rows kk..3 of each column kk.
                let target = &mut work[k];
                for kk in 0..3 {
                    let (f0, f1, f2) = (-f[3 * kk], -f[3 * kk + 1], -f[3 * kk + 2]);
                    for rr in kk..3 {
                        let mut v = target[3 * rr + kk];
                        v += f[3 * rr] * f0;
                        v += f[3 * rr + 1] * f1;
                        v += f[3 * rr + 2] * f2;
                        target[3 * rr + kk] = v;
                    }
                }
                for (&row, l) in self.l_rows[at + 1..end].iter().zip(&self.l_blocks[at + 1..end]) {
                    let target = &mut work[row as usize];
                    for kk in 0..3 {
                        let (f0, f1, f2) = (-f[3 * kk], -f[3 * kk + 1], -f[3 * kk + 2]);
                        for rr in 0..3 {
                            let mut v = target[3 * rr + kk];
                            v += l[3 * rr] * f0;
                            v += l[3 * rr + 1] * f1;
                            v += l[3 * rr + 2] * f2;
                            target[3 * rr + kk] = v;
                        }
                    }
                }
            }
            // The three scalar columns of block K in turn: finish column kk, then apply it to
            // the columns after it. The diagonal block first, which gives the divisors and the
            // factors; then each block below, where every entry takes the same steps in the
            // same order as three passes over the column would give it.
            let (begin, end) = (self.l_offsets[k], self.l_offsets[k + 1]);
            let mut denom = [0.0; 3];
            let mut factor = [0.0; 9];
            let diagonal = &mut work[k];
            for kk in 0..3 {
                let diag = diagonal[3 * kk + kk];
                if diag.is_nan() || diag <= 0.0 {
                    for &row in &self.l_rows[begin..end] {
                        work[row as usize] = [0.0; 9];
                    }
                    return false;
                }
                denom[kk] = diag.sqrt();
                let l = &mut self.l_blocks[begin];
                for rr in kk..3 {
                    l[3 * rr + kk] = diagonal[3 * rr + kk] / denom[kk];
                }
                for later in kk + 1..3 {
                    factor[3 * later + kk] = -l[3 * later + kk];
                    for rr in later..3 {
                        diagonal[3 * rr + later] += l[3 * rr + kk] * factor[3 * later + kk];
                    }
                }
            }
            for (&row, l) in self.l_rows[begin + 1..end].iter().zip(&mut self.l_blocks[begin + 1..end]) {
                let target = &mut work[row as usize];
                for kk in 0..3 {
                    for rr in 0..3 {
                        l[3 * rr + kk] = target[3 * rr + kk] / denom[kk];
                    }
                    for later in kk + 1..3 {
                        for rr in 0..3 {
                            target[3 * rr + later] += l[3 * rr + kk] * factor[3 * later + kk];
                        }
                    }
                }
                *target = [0.0; 9];
            }
            // Only the lower triangle of the diagonal block was written (in L, the upper entries
            // stay zero); the work block's upper entries hold A's, cleared here.
            work[k] = [0.0; 9];
        }
        true
    }

    /// Solves `A x = b` in place with the last successful factorisation: `L y = b`, then
    /// `Lᵀ x = y`. Returns false on a zero diagonal entry of `L` (which a successful
    /// factorisation does not produce).
    pub(super) fn solve_in_place(&self, b: &mut [f64]) -> bool {
        let n = self.work.len();
        assert_eq!(b.len(), 3 * n, "one right-hand side entry per scalar column");
        for k in 0..n {
            let (begin, end) = (self.l_offsets[k], self.l_offsets[k + 1]);
            let d = &self.l_blocks[begin];
            // The diagonal block's three columns in turn, then the rows below, where each entry
            // takes the three columns' updates in column order.
            let mut x = [0.0; 3];
            for kk in 0..3 {
                let l_kk = d[3 * kk + kk];
                if l_kk == 0.0 {
                    return false;
                }
                b[3 * k + kk] /= l_kk;
                x[kk] = b[3 * k + kk];
                for rr in kk + 1..3 {
                    b[3 * k + rr] -= d[3 * rr + kk] * x[kk];
                }
            }
            for (&row, l) in self.l_rows[begin + 1..end].iter().zip(&self.l_blocks[begin + 1..end]) {
                let r = 3 * row as usize;
                let target = &mut b[r..r + 3];
                for (rr, t) in target.iter_mut().enumerate() {
                    let mut v = *t;
                    v -= l[3 * rr] * x[0];
                    v -= l[3 * rr + 1] * x[1];
                    v -= l[3 * rr + 2] * x[2];
                    *t = v;
                }
            }
        }
        for i in (0..n).rev() {
            let (begin, end) = (self.l_offsets[i], self.l_offsets[i + 1]);
            let d = &self.l_blocks[begin];
            for ii in (0..3).rev() {
                let l_ii = d[3 * ii + ii];
                if l_ii == 0.0 {
                    return false;
                }
                let mut x_i = b[3 * i + ii];
                for rr in ii + 1..3 {
                    x_i -= d[3 * rr + ii] * b[3 * i + rr];
                }
                for (&row, l) in self.l_rows[begin + 1..end].iter().zip(&self.l_blocks[begin + 1..end]) {
                    let r = 3 * row as usize;
                    for rr in 0..3 {
                        x_i -= l[3 * rr + ii] * b[r + rr];
                    }
                }
                b[3 * i + ii] = x_i / l_ii;
            }
        }
        true
    }
}

/// The pattern of each row `k` of the Cholesky factor of a symmetric pattern of `n` columns,
/// below the diagonal: the columns `j < k` reached from `A`'s entries `(k, i)`, `i < k`, up the
/// elimination tree (Liu, "The role of elimination trees in sparse factorization", SIAM J.
/// Matrix Anal. Appl. 1990), ascending. `upper(k)` gives the rows `i < k` of column `k` of `A`
/// (any order). Returns per row the offsets into the columns, and the columns.
pub(super) fn row_patterns<I: IntoIterator<Item = usize>>(
    n: usize,
    upper: impl Fn(usize) -> I,
) -> (Vec<usize>, Vec<u32>) {
    let mut parent = vec![NONE; n];
    let mut ancestor = vec![NONE; n];
    for k in 0..n {
        for row in upper(k) {
            let mut i = row;
            while i < k {
                let next = ancestor[i];
                ancestor[i] = k;
                if next == NONE {
                    parent[i] = k;
                    break;
                }
                i = next;
            }
        }
    }
    let mut marks = vec![false; n];
    let mut reached = Vec::new();
    let mut offsets = Vec::with_capacity(n + 1);
    let mut columns = Vec::new();
    offsets.push(0);
    for k in 0..n {
        for row in upper(k) {
            let mut i = row;
            while i != NONE && i < k && !marks[i] {
                marks[i] = true;
                reached.push(i);
                i = parent[i];
            }
        }
        reached.sort_unstable();
        for &j in &reached {
            marks[j] = false;
        }
        columns.extend(reached.drain(..).map(|j| j as u32));
        offsets.push(columns.len());
    }
    (offsets, columns)
}

#[cfg(test)]
mod tests {
    use super::super::sparse_cholesky::SparseCholesky;
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random symmetric positive-definite matrix of `n` dense 3 × 3 blocks (diagonally
    /// dominant): a chain of blocks, as odometry gives, plus `chords` random ones, as loop
    /// closures give. Returns the block columns' rows (both triangles, some repeated) and the
    /// dense matrix.
    fn random_block_spd(n: usize, chords: usize, rng: &mut ChaCha8Rng) -> (Vec<Vec<u32>>, Vec<Vec<f64>>) {
        let mut links: Vec<(usize, usize)> = (1..n).map(|k| (k - 1, k)).collect();
        for _ in 0..chords {
            links.push((rng.random_range(0..n), rng.random_range(0..n)));
        }
        let mut columns = vec![Vec::new(); n];
        let mut dense = vec![vec![0.0f64; 3 * n]; 3 * n];
        for &(a, b) in &links {
            columns[a].push(b as u32);
            columns[b].push(a as u32);
            for ri in 0..3 {
                for ci in 0..3 {
                    let v = rng.random_range(-1.0..1.0);
                    if a == b && ci > ri {
                        continue;
                    }
                    dense[3 * a + ri][3 * b + ci] = v;
                    dense[3 * b + ci][3 * a + ri] = v;
                }
            }
        }
        for (i, line) in dense.iter_mut().enumerate() {
            let off: f64 = line.iter().enumerate().filter(|&(j, _)| j != i).map(|(_, v)| v.abs()).sum();
            line[i] = off + rng.random_range(0.1..2.0);
        }
        (columns, dense)
    }

    /// The blocks that [`BlockCholesky::factor`] takes, from the dense matrix.
    fn lower_blocks(c: &BlockCholesky, dense: &[Vec<f64>]) -> Vec<Block> {
        let mut blocks = Vec::new();
        for col in 0..c.block_columns() {
            for &row in c.lower_pattern(col) {
                let mut b = [0.0; 9];
                for ri in 0..3 {
                    for ci in 0..3 {
                        b[3 * ri + ci] = dense[3 * row as usize + ri][3 * col + ci];
                    }
                }
                blocks.push(b);
            }
        }
        blocks
    }

    /// The scalar reference's input: the CSC pattern (both triangles, as the dense matrix has
    /// it, which includes every entry of every block) and its values.
    fn scalar(dense: &[Vec<f64>]) -> (SparseCholesky, Vec<f64>) {
        let n = dense.len();
        let (mut offsets, mut rows, mut values) = (vec![0], Vec::new(), Vec::new());
        for col in 0..n {
            for (row, line) in dense.iter().enumerate() {
                if line[col] != 0.0 || (row / 3 == col / 3) {
                    rows.push(row);
                    values.push(line[col]);
                }
            }
            offsets.push(rows.len());
        }
        (SparseCholesky::new(offsets, rows), values)
    }

    /// `L`'s entries as the reference lists them: (row, column, value) column by column, rows
    /// ascending, structural zeros of the diagonal blocks' upper triangles left out.
    fn entries(c: &BlockCholesky) -> Vec<(usize, usize, f64)> {
        let mut out = Vec::new();
        for col in 0..c.block_columns() {
            let range = c.l_offsets[col]..c.l_offsets[col + 1];
            for kk in 0..3 {
                for (&row, block) in c.l_rows[range.clone()].iter().zip(&c.l_blocks[range.clone()]) {
                    let first = if row as usize == col { kk } else { 0 };
                    for rr in first..3 {
                        out.push((3 * row as usize + rr, 3 * col + kk, block[3 * rr + kk]));
                    }
                }
            }
        }
        out
    }

    fn bits(entries: &[(usize, usize, f64)]) -> Vec<(usize, usize, u64)> {
        entries.iter().map(|&(r, c, v)| (r, c, v.to_bits())).collect()
    }

    #[test]
    fn bit_identical_to_the_scalar_factorisation() {
        let mut rng = ChaCha8Rng::seed_from_u64(23);
        for (n, chords) in [(1, 0), (1, 2), (2, 0), (3, 3), (12, 4), (40, 0), (60, 30), (150, 12), (200, 400)]
        {
            let (columns, dense) = random_block_spd(n, chords, &mut rng);
            let mut ours = BlockCholesky::new(&columns);
            let (mut reference, values) = scalar(&dense);
            for round in 0..3 {
                let scale = 1.0 + 0.37 * round as f64;
                let scaled: Vec<Vec<f64>> =
                    dense.iter().map(|line| line.iter().map(|v| v * scale).collect()).collect();
                assert!(ours.factor(&lower_blocks(&ours, &scaled)), "{n} blocks");
                let values: Vec<f64> = values.iter().map(|v| v * scale).collect();
                assert!(reference.factor(&values));
                assert_eq!(
                    bits(&entries(&ours)),
                    bits(&reference.factor_entries()),
                    "{n} blocks, round {round}"
                );
                let rhs: Vec<f64> = (0..3 * n).map(|_| rng.random_range(-5.0..5.0)).collect();
                let (mut x, mut expected) = (rhs.clone(), rhs);
                assert!(ours.solve_in_place(&mut x));
                assert!(reference.solve_in_place(&mut expected));
                let b = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(b(&x), b(&expected), "{n} blocks, round {round}");
            }
        }
    }

    #[test]
    fn the_pattern_may_be_given_by_either_triangle_with_repeats() {
        // Block 0 linked to 2 and 3, 1 to 3: as the lower triangle, as the upper, and as both
        // with repeats and diagonals.
        let lower = [vec![2, 3], vec![3], vec![], vec![]];
        let upper = [vec![], vec![], vec![0], vec![0, 1]];
        let both = [vec![0, 2, 3, 3], vec![3, 1], vec![0, 2], vec![1, 0, 0]];
        let patterns: Vec<Vec<Vec<u32>>> = [&lower, &upper, &both]
            .iter()
            .map(|p| {
                let c = BlockCholesky::new(p.as_slice());
                (0..4).map(|col| c.lower_pattern(col).to_vec()).collect()
            })
            .collect();
        let expected = vec![vec![0, 2, 3], vec![1, 3], vec![2], vec![3]];
        assert!(patterns.iter().all(|p| *p == expected), "{patterns:?}");
        // Eliminating 0 joins 2 and 3: L has a block (3, 2) that A has not.
        let c = BlockCholesky::new(&lower);
        assert_eq!(&c.l_rows[c.l_offsets[2]..c.l_offsets[3]], &[2, 3]);
        assert_eq!(c.lower_block_count(), 7);
        // Where each column's blocks start in `factor`'s input: after 3, 2 and 1 blocks.
        assert_eq!((0..4).map(|col| c.lower_offset(col)).collect::<Vec<_>>(), vec![0, 3, 5, 6]);
    }

    #[test]
    fn an_indefinite_matrix_fails_and_leaves_the_work_space_clean() {
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let (columns, dense) = random_block_spd(30, 10, &mut rng);
        let mut c = BlockCholesky::new(&columns);
        let good = lower_blocks(&c, &dense);
        // A negative pivot in the middle column of block 17's diagonal.
        let mut bad = dense.clone();
        bad[3 * 17 + 1][3 * 17 + 1] = -1.0;
        assert!(!c.factor(&lower_blocks(&c, &bad)));
        assert!(c.work.iter().all(|b| b.iter().all(|v| *v == 0.0)), "work space cleared");
        let mut nan = dense.clone();
        nan[0][0] = f64::NAN;
        assert!(!c.factor(&lower_blocks(&c, &nan)));
        // Afterwards a good matrix gives what a fresh factorisation gives.
        assert!(c.factor(&good));
        let mut fresh = BlockCholesky::new(&columns);
        assert!(fresh.factor(&good));
        assert_eq!(bits(&entries(&c)), bits(&entries(&fresh)));
        // The identity's blocks solve to the right-hand side itself.
        let mut id = BlockCholesky::new(&[vec![1], vec![]]);
        let eye = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(id.factor(&[eye, [0.0; 9], eye]));
        let mut b = [1.0, -2.0, 3.0, 4.0, 5.0, -6.0];
        assert!(id.solve_in_place(&mut b));
        assert_eq!(b, [1.0, -2.0, 3.0, 4.0, 5.0, -6.0]);
    }
}
