//! Sparse Cholesky factorisation `A = L Lᵀ` of a symmetric positive-definite matrix in
//! compressed sparse column (CSC) form: the reference that [`super::block_cholesky`], which the
//! pose graph uses, is checked against bit for bit (test builds only).
//!
//! The numeric phase is the left-looking algorithm of `nalgebra-sparse`'s `CscCholesky` (a port
//! of Davis' CSparse) operation for operation, in the same order, so its factor and solutions
//! are bit-identical to that crate's (checked by the tests against it). What differs is the
//! work around the arithmetic: the symbolic phase clears only the marks it set (that crate
//! clears all `n` per column, `O(n²)`), an update from column `j` of `L` starts at row `k`
//! instead of scanning the rows above it, three consecutive columns with the same rows below
//! their diagonal block (a 3×3-block pattern such as the pose graph's) update the column being
//! factorised in one pass, each entry receiving their three updates in the same order, and the
//! triangular solves find the diagonal as the first entry of its column without searching.

use super::block_cholesky::row_patterns;

/// The symbolic factorisation of a pattern and the numeric work space, reused across
/// factorisations of matrices with that pattern.
pub(super) struct SparseCholesky {
    /// The pattern of `A`: per column, the offsets into `a_rows` (sorted rows, both triangles).
    a_offsets: Vec<usize>,
    a_rows: Vec<usize>,
    /// The pattern of `L` (per column, sorted rows starting with the diagonal) and its values.
    /// Rows and columns are held as `u32` (half the memory of the largest index arrays; a
    /// pattern has fewer than 2³² columns, see [`Self::new`]).
    l_offsets: Vec<usize>,
    l_rows: Vec<u32>,
    l_values: Vec<f64>,
    /// The pattern of `Lᵀ`: per row `k` of `L`, its columns `j ≤ k`, ascending.
    u_offsets: Vec<usize>,
    u_cols: Vec<u32>,
    /// Dense accumulator of the column being factorised; all zero between columns.
    work_x: Vec<f64>,
    /// Per column `j` of `L`, the entry of the row the factorisation has reached.
    work_c: Vec<usize>,
    /// Per column of `A`, its first entry on or below the diagonal.
    a_lower_begin: Vec<usize>,
    /// Per column `j` of `L`: whether columns `j + 1` and `j + 2` exist and have the rows of
    /// column `j` after its first one and two (the columns of one 3×3 diagonal block).
    block_start: Vec<bool>,
}

impl SparseCholesky {
    /// The symbolic factorisation of the `n × n` symmetric pattern given by CSC column offsets
    /// (`n + 1` of them) and sorted row indices, including every diagonal entry. Panics if
    /// `n` is 2³² or more.
    pub(super) fn new(a_offsets: Vec<usize>, a_rows: Vec<usize>) -> Self {
        let n = a_offsets.len() - 1;
        assert!(u32::try_from(n).is_ok(), "{n} columns: at most u32::MAX");
        // Row k of L: the columns below the diagonal, then the diagonal.
        let (below_offsets, below_cols) = row_patterns(n, |k| {
            a_rows[a_offsets[k]..a_offsets[k + 1]].iter().copied().filter(move |&r| r < k)
        });
        let mut u_offsets = Vec::with_capacity(n + 1);
        let mut u_cols = Vec::with_capacity(below_cols.len() + n);
        u_offsets.push(0);
        for k in 0..n {
            u_cols.extend_from_slice(&below_cols[below_offsets[k]..below_offsets[k + 1]]);
            u_cols.push(k as u32);
            u_offsets.push(u_cols.len());
        }
        // L's columns, the transpose: rows in ascending order, the diagonal first.
        let mut l_offsets = vec![0usize; n + 1];
        for &j in &u_cols {
            l_offsets[j as usize + 1] += 1;
        }
        for j in 0..n {
            l_offsets[j + 1] += l_offsets[j];
        }
        let mut fill = l_offsets[..n].to_vec();
        let mut l_rows = vec![0u32; u_cols.len()];
        for k in 0..n {
            for &j in &u_cols[u_offsets[k]..u_offsets[k + 1]] {
                l_rows[fill[j as usize]] = k as u32;
                fill[j as usize] += 1;
            }
        }
        let a_lower_begin = (0..n)
            .map(|k| a_offsets[k] + a_rows[a_offsets[k]..a_offsets[k + 1]].partition_point(|&r| r < k))
            .collect();
        let rows_of = |j: usize| &l_rows[l_offsets[j]..l_offsets[j + 1]];
        let block_start = (0..n)
            .map(|j| j + 2 < n && rows_of(j + 1) == &rows_of(j)[1..] && rows_of(j + 2) == &rows_of(j)[2..])
            .collect();
        Self {
            a_offsets,
            a_rows,
            a_lower_begin,
            block_start,
            l_values: vec![0.0; l_rows.len()],
            l_offsets,
            l_rows,
            u_offsets,
            u_cols,
            work_x: vec![0.0; n],
            work_c: vec![0; n],
        }
    }

    /// Factorises the matrix with `values` (one per entry of the pattern; only the lower
    /// triangle is read). Returns false if it is not positive definite.
    pub(super) fn factor(&mut self, values: &[f64]) -> bool {
        let n = self.work_x.len();
        assert_eq!(values.len(), self.a_rows.len(), "one value per pattern entry");
        self.work_c.copy_from_slice(&self.l_offsets[..n]);
        for k in 0..n {
            let x = &mut self.work_x;
            x[k] = 0.0;
            // The entries above the diagonal are skipped (`nalgebra-sparse` tests each row).
            let (a_begin, a_end) = (self.a_lower_begin[k], self.a_offsets[k + 1]);
            for (&row, &v) in self.a_rows[a_begin..a_end].iter().zip(&values[a_begin..a_end]) {
                x[row] = v;
            }
            // Row k of L: its columns j < k in ascending order, then the diagonal.
            let lane = &self.u_cols[self.u_offsets[k]..self.u_offsets[k + 1]];
            let (&diagonal, left) = lane.split_last().expect("row k of L holds the diagonal");
            debug_assert_eq!(diagonal as usize, k);
            self.work_c[k] += 1;
            let mut i = 0;
            while i < left.len() {
                let j = left[i] as usize;
                // The entry of row k in column j; the rows after it are the ones below k.
                let at = self.work_c[j];
                let end = self.l_offsets[j + 1];
                if self.block_start[j]
                    && i + 2 < left.len()
                    && left[i + 1] as usize == j + 1
                    && left[i + 2] as usize == j + 2
                {
                    // Columns j, j + 1, j + 2 have the same rows from row k on (k is below their
                    // diagonal block): each entry takes the three updates in column order, as
                    // three separate passes would give them.
                    let (at1, at2) = (self.work_c[j + 1], self.work_c[j + 2]);
                    let len = end - at;
                    let f0 = -self.l_values[at];
                    let f1 = -self.l_values[at1];
                    let f2 = -self.l_values[at2];
                    self.work_c[j] = at + 1;
                    self.work_c[j + 1] = at1 + 1;
                    self.work_c[j + 2] = at2 + 1;
                    let rows = &self.l_rows[at..end];
                    let (c0, c1, c2) = (
                        &self.l_values[at..end],
                        &self.l_values[at1..at1 + len],
                        &self.l_values[at2..at2 + len],
                    );
                    for (((&z, &l0), &l1), &l2) in rows.iter().zip(c0).zip(c1).zip(c2) {
                        let z = z as usize;
                        let mut v = x[z];
                        v += l0 * f0;
                        v += l1 * f1;
                        v += l2 * f2;
                        x[z] = v;
                    }
                    i += 3;
                } else {
                    let factor = -self.l_values[at];
                    self.work_c[j] = at + 1;
                    for (&z, &l) in self.l_rows[at..end].iter().zip(&self.l_values[at..end]) {
                        x[z as usize] += l * factor;
                    }
                    i += 1;
                }
            }
            let diag = x[k];
            let (l_begin, l_end) = (self.l_offsets[k], self.l_offsets[k + 1]);
            if diag.is_nan() || diag <= 0.0 {
                x.fill(0.0);
                return false;
            }
            let denom = diag.sqrt();
            for (&p, l) in self.l_rows[l_begin..l_end].iter().zip(&mut self.l_values[l_begin..l_end]) {
                let p = p as usize;
                *l = x[p] / denom;
                x[p] = 0.0;
            }
        }
        true
    }

    /// Every entry of `L` as (row, column, value), column by column.
    pub(super) fn factor_entries(&self) -> Vec<(usize, usize, f64)> {
        let n = self.work_x.len();
        (0..n)
            .flat_map(|j| {
                let range = self.l_offsets[j]..self.l_offsets[j + 1];
                self.l_rows[range.clone()]
                    .iter()
                    .zip(&self.l_values[range])
                    .map(move |(&r, &v)| (r as usize, j, v))
            })
            .collect()
    }

    /// Solves `A x = b` in place with the last successful factorisation: `L y = b`, then
    /// `Lᵀ x = y`. Returns false on a zero diagonal of `L` (which a successful factorisation
    /// does not produce).
    pub(super) fn solve_in_place(&self, b: &mut [f64]) -> bool {
        let n = self.work_x.len();
        assert_eq!(b.len(), n, "one right-hand side entry per column");
        for k in 0..n {
            let (begin, end) = (self.l_offsets[k], self.l_offsets[k + 1]);
            let l_kk = self.l_values[begin];
            if l_kk == 0.0 {
                return false;
            }
            b[k] /= l_kk;
            let x_k = b[k];
            for (&i, &l_ik) in self.l_rows[begin + 1..end].iter().zip(&self.l_values[begin + 1..end]) {
                b[i as usize] -= l_ik * x_k;
            }
        }
        for i in (0..n).rev() {
            let (begin, end) = (self.l_offsets[i], self.l_offsets[i + 1]);
            let l_ii = self.l_values[begin];
            if l_ii == 0.0 {
                return false;
            }
            let mut x_i = b[i];
            for (&k, &l_ki) in self.l_rows[begin + 1..end].iter().zip(&self.l_values[begin + 1..end]) {
                x_i -= l_ki * b[k as usize];
            }
            b[i] = x_i / l_ii;
        }
        true
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::DMatrix;
    use nalgebra_sparse::factorization::CscCholesky;
    use nalgebra_sparse::pattern::SparsityPattern;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A random sparse symmetric positive-definite matrix (diagonally dominant, so every
    /// factorisation succeeds) in CSC form: offsets, rows, values.
    /// With `block > 1`, the pattern is one of `block × block` blocks (all or none of a block).
    fn random_spd(
        n: usize,
        block: usize,
        density: f64,
        rng: &mut ChaCha8Rng,
    ) -> (Vec<usize>, Vec<usize>, Vec<f64>) {
        let blocks = n.div_ceil(block);
        let linked: Vec<Vec<bool>> =
            (0..blocks).map(|_| (0..blocks).map(|_| rng.random_bool(density)).collect()).collect();
        // Below the diagonal: (row, column, value).
        let mut lower = Vec::new();
        for i in 0..n {
            for j in 0..i {
                let (bi, bj) = (i / block, j / block);
                if bi == bj || linked[bi.max(bj)][bi.min(bj)] {
                    lower.push((i, j, rng.random_range(-1.0..1.0)));
                }
            }
        }
        let mut dense = vec![vec![0.0f64; n]; n];
        for &(i, j, v) in &lower {
            dense[i][j] = v;
            dense[j][i] = v;
        }
        for (i, line) in dense.iter_mut().enumerate() {
            let off: f64 = line.iter().map(|v| v.abs()).sum();
            line[i] = off + rng.random_range(0.1..2.0);
        }
        let (mut offsets, mut rows, mut values) = (vec![0], Vec::new(), Vec::new());
        for col in 0..n {
            for (row, line) in dense.iter().enumerate() {
                if line[col] != 0.0 {
                    rows.push(row);
                    values.push(line[col]);
                }
            }
            offsets.push(rows.len());
        }
        (offsets, rows, values)
    }

    #[test]
    fn bit_identical_to_nalgebra_sparse() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let cases = [(1, 1, 0.0), (2, 1, 1.0), (7, 1, 0.3), (40, 1, 0.08), (120, 1, 0.03), (90, 1, 0.5)];
        let block_cases =
            [(3, 3, 0.0), (9, 3, 1.0), (60, 3, 0.1), (300, 3, 0.02), (301, 3, 0.03), (120, 2, 0.1)];
        for (n, block, density) in cases.into_iter().chain(block_cases) {
            let (offsets, rows, values) = random_spd(n, block, density, &mut rng);
            let pattern =
                SparsityPattern::try_from_offsets_and_indices(n, n, offsets.clone(), rows.clone()).unwrap();
            let mut ours = SparseCholesky::new(offsets, rows);
            if block == 3 {
                assert!(ours.block_start.iter().any(|b| *b), "n {n}: the fused update is exercised");
            }
            let symbolic = nalgebra_sparse::factorization::CscSymbolicCholesky::factor(pattern);
            let l_rows: Vec<usize> = ours.l_rows.iter().map(|&r| r as usize).collect();
            assert_eq!(l_rows, symbolic.l_pattern().minor_indices(), "n {n}");
            assert_eq!(ours.l_offsets, symbolic.l_pattern().major_offsets(), "n {n}");
            let mut theirs = CscCholesky::factor_numerical(symbolic, &values).unwrap();
            for round in 0..3 {
                let values: Vec<f64> = values.iter().map(|v| v * (1.0 + 0.37 * round as f64)).collect();
                assert!(ours.factor(&values));
                theirs.refactor(&values).unwrap();
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&ours.l_values), bits(theirs.l().values()), "n {n}");
                let rhs: Vec<f64> = (0..n).map(|_| rng.random_range(-5.0..5.0)).collect();
                let mut x = rhs.clone();
                assert!(ours.solve_in_place(&mut x));
                let mut expected = DMatrix::from_column_slice(n, 1, &rhs);
                theirs.solve_mut(&mut expected);
                assert_eq!(bits(&x), bits(expected.as_slice()), "n {n}");
            }
        }
    }

    #[test]
    fn an_indefinite_matrix_fails_and_leaves_the_work_space_clean() {
        // [[1, 2], [2, 1]] is indefinite; the identity afterwards factorises exactly.
        let mut c = SparseCholesky::new(vec![0, 2, 4], vec![0, 1, 0, 1]);
        assert!(!c.factor(&[1.0, 2.0, 2.0, 1.0]));
        assert!(c.work_x.iter().all(|v| *v == 0.0));
        assert!(c.factor(&[4.0, 0.0, 0.0, 9.0]));
        let mut b = [8.0, 9.0];
        assert!(c.solve_in_place(&mut b));
        assert_eq!(b, [2.0, 1.0]);
    }
}
