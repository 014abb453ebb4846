//! Fixed-size linear algebra of the WBIC: the SVD pseudo-inverse of eq. (3) and the dynamically
//! consistent pseudo-inverse of eq. (4), for the row counts the hierarchy needs (3 for a
//! task, 12 or 18 for the contact Jacobian of up to four feet and two knee pads). Everything lives on the stack.

#[cfg(test)]
use nalgebra::SVector;
use nalgebra::{SMatrix, SymmetricEigen};

/// Velocity dimension of LocoMan: 6 floating-base + 18 joints.
pub const NV: usize = 24;

/// Rows of the contact Jacobian: 3 per contact point, four feet and two knee pads (unused rows
/// are zero).
pub const CONTACT_ROWS: usize = 18;

/// `nv × nv`.
pub type MatN = SMatrix<f64, NV, NV>;

/// When a singular value counts as zero: `σ ≤ max(rcond·σ_max, atol)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PinvTolerance {
    pub rcond: f64,
    pub atol: f64,
}

impl PinvTolerance {
    #[inline]
    fn cut(&self, sigma_max: f64) -> f64 {
        (self.rcond * sigma_max).max(self.atol)
    }
}

/// The mass matrix factored as `A = LᵀL` along the kinematic tree (Featherstone's LTL
/// factorization): `L` is lower triangular with nonzeros only where a column is an ancestor of
/// its row, so factoring and solving cost a few hundred flops instead of a dense Cholesky's
/// thousands, and nothing fills in. The floating base counts as a chain of its six coordinates.
#[derive(Debug, Clone)]
pub struct MassFactor {
    /// Parent of each velocity index in the tree, `NONE` for the root.
    parent: [usize; NV],
    /// 1 where `L` may be nonzero (a coordinate and its ancestors), 0 elsewhere.
    pattern: Box<MatN>,
    l: Box<MatN>,
    /// Ancestors of each coordinate (the first `ancestor_count[k]` of row `k`), nearest first,
    /// and `L`'s entries there after [`MassFactor::factor`]: row `k` of `L` off its diagonal.
    ancestors: Box<[[usize; NV]; NV]>,
    ancestor_count: [usize; NV],
    row_values: Box<[[f64; NV]; NV]>,
    inv_diag: [f64; NV],
}

const NONE: usize = usize::MAX;

impl MassFactor {
    /// A factor for the tree whose body `i ≥ 1` hangs from body `parent[i]` by the joint of
    /// velocity index `5 + i` (the `locoman_model::Model` layout).
    pub fn new(body_parent: &[usize]) -> MassFactor {
        assert_eq!(
            body_parent.len(),
            NV - 5,
            "one body per joint plus the base"
        );
        let mut parent = [NONE; NV];
        for (i, p) in parent.iter_mut().enumerate().take(6).skip(1) {
            *p = i - 1;
        }
        for (body, &pb) in body_parent.iter().enumerate().skip(1) {
            parent[5 + body] = if pb == 0 { 5 } else { 5 + pb };
            assert!(parent[5 + body] < 5 + body, "bodies in topological order");
        }
        let mut pattern = MatN::zeros();
        let mut ancestors = Box::new([[0usize; NV]; NV]);
        let mut ancestor_count = [0usize; NV];
        for k in 0..NV {
            pattern[(k, k)] = 1.0;
            let mut i = parent[k];
            while i != NONE {
                pattern[(k, i)] = 1.0;
                ancestors[k][ancestor_count[k]] = i;
                ancestor_count[k] += 1;
                i = parent[i];
            }
        }
        MassFactor {
            parent,
            pattern: Box::new(pattern),
            l: Box::new(MatN::zeros()),
            ancestors,
            ancestor_count,
            row_values: Box::new([[0.0; NV]; NV]),
            inv_diag: [0.0; NV],
        }
    }

    /// Factors `a` (symmetric positive definite; only entries between a coordinate and its
    /// ancestors are read). Returns false if a pivot is not positive.
    pub fn factor(&mut self, a: &MatN) -> bool {
        let l = &mut *self.l;
        l.copy_from(a);
        let p = &self.parent;
        for k in (0..NV).rev() {
            let d = l[(k, k)];
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            let d = d.sqrt();
            l[(k, k)] = d;
            let mut i = p[k];
            while i != NONE {
                l[(k, i)] /= d;
                i = p[i];
            }
            let mut i = p[k];
            while i != NONE {
                let lki = l[(k, i)];
                let mut j = i;
                while j != NONE {
                    l[(i, j)] -= lki * l[(k, j)];
                    j = p[j];
                }
                i = p[i];
            }
        }
        // Clear what the factorization did not write (A's other entries), and keep each row's
        // entries compactly for the solves.
        l.component_mul_assign(&self.pattern);
        for k in 0..NV {
            self.inv_diag[k] = 1.0 / l[(k, k)];
            for (n, &i) in self.ancestors[k][..self.ancestor_count[k]]
                .iter()
                .enumerate()
            {
                self.row_values[k][n] = l[(k, i)];
            }
        }
        true
    }

    /// Solves `A x = b` in place (after [`MassFactor::factor`]).
    pub fn solve_in_place(&self, x: &mut [f64]) {
        let (l, p) = (&*self.l, &self.parent);
        // Lᵀ y = b, from the leaves up.
        for k in (0..NV).rev() {
            x[k] /= l[(k, k)];
            let xk = x[k];
            let mut i = p[k];
            while i != NONE {
                x[i] -= l[(k, i)] * xk;
                i = p[i];
            }
        }
        // L x = y, from the root down.
        for k in 0..NV {
            let mut s = x[k];
            let mut i = p[k];
            while i != NONE {
                s -= l[(k, i)] * x[i];
                i = p[i];
            }
            x[k] = s / l[(k, k)];
        }
    }

    /// `A⁻¹ mᵀ` for an `R`-row `m`.
    pub fn solve_transposed<const R: usize>(
        &self,
        m: &SMatrix<f64, R, NV>,
        out: &mut SMatrix<f64, NV, R>,
    ) {
        // All R right-hand sides at once, one coordinate's R values side by side (which is
        // how `m` stores its columns), so the inner loops run over contiguous memory; each
        // row of L touches only its coordinate's ancestors (at most nine here).
        let mut w = [[0.0f64; R]; NV];
        for (c, wc) in w.iter_mut().enumerate() {
            for (r, x) in wc.iter_mut().enumerate() {
                *x = m[(r, c)];
            }
        }
        // Lᵀ y = b, from the leaves up.
        for k in (0..NV).rev() {
            let inv = self.inv_diag[k];
            let mut wk = w[k];
            for x in wk.iter_mut() {
                *x *= inv;
            }
            w[k] = wk;
            let n = self.ancestor_count[k];
            for (&i, &lki) in self.ancestors[k][..n].iter().zip(&self.row_values[k][..n]) {
                for (x, y) in w[i].iter_mut().zip(&wk) {
                    *x -= lki * y;
                }
            }
        }
        // L x = y, from the root down.
        for k in 0..NV {
            let mut acc = w[k];
            let n = self.ancestor_count[k];
            for (&i, &lki) in self.ancestors[k][..n].iter().zip(&self.row_values[k][..n]) {
                for (x, y) in acc.iter_mut().zip(&w[i]) {
                    *x -= lki * y;
                }
            }
            let inv = self.inv_diag[k];
            for (x, a) in w[k].iter_mut().zip(&acc) {
                *x = a * inv;
            }
        }
        for (c, wc) in w.iter().enumerate() {
            for (r, x) in wc.iter().enumerate() {
                out[(c, r)] = *x;
            }
        }
    }
}

/// `out = mt g⁻¹` on the leading `n × n` block of a symmetric `g` (the other columns of `out`
/// zero), by Cholesky, if `g − shift·I` is positive definite on that block, i.e. every
/// eigenvalue of the block exceeds `shift`. Returns false otherwise (the caller then takes the
/// eigen path).
fn solve_if_well_conditioned<const R: usize>(
    g: &SMatrix<f64, R, R>,
    n: usize,
    shift: f64,
    mt: &SMatrix<f64, NV, R>,
    out: &mut SMatrix<f64, NV, R>,
) -> bool {
    // Row-major factor: l[i][k], k ≤ i.
    let mut l = [[0.0f64; R]; R];
    for pass in 0..2 {
        // Pass 0 tests g − shift·I; pass 1 factors g itself.
        let s = if pass == 0 { shift } else { 0.0 };
        for j in 0..n {
            let (lj, rest) = l.split_at_mut(j + 1);
            let lj = &mut lj[j];
            let d = g[(j, j)] - s - lj[..j].iter().map(|x| x * x).sum::<f64>();
            if d.is_nan() || d <= 0.0 {
                return false;
            }
            let d = d.sqrt();
            lj[j] = d;
            let inv = 1.0 / d;
            for (off, li) in rest[..n - j - 1].iter_mut().enumerate() {
                let i = j + 1 + off;
                let dot: f64 = li[..j].iter().zip(&lj[..j]).map(|(a, b)| a * b).sum();
                li[j] = (g[(i, j)] - dot) * inv;
            }
        }
    }
    // Each row y of out solves g yᵀ = (row of mt)ᵀ: L z = b, then Lᵀ y = z (with the
    // diagonal's reciprocals: a division per entry would be most of the time here).
    let mut inv_d = [0.0f64; R];
    for (i, d) in inv_d.iter_mut().enumerate().take(n) {
        *d = 1.0 / l[i][i];
    }
    for row in 0..NV {
        let mut y = [0.0f64; R];
        for i in 0..n {
            let dot: f64 = l[i][..i].iter().zip(&y[..i]).map(|(a, b)| a * b).sum();
            y[i] = (mt[(row, i)] - dot) * inv_d[i];
        }
        for i in (0..n).rev() {
            y[i] *= inv_d[i];
            let yi = y[i];
            for (yk, lik) in y[..i].iter_mut().zip(&l[i][..i]) {
                *yk -= lik * yi;
            }
        }
        for (c, v) in y.iter().enumerate() {
            out[(row, c)] = *v;
        }
    }
    true
}

macro_rules! pseudo_inverses {
    ($r:literal, $pinv:ident, $dyn_pinv:ident, $from_gram:ident) => {
        /// `out = mt (m mt)⁺` for the first `rows` rows of `m` (the others must be zero), the
        /// pseudo-inverse of the symmetric Gram matrix taken through its eigenvalues λ, `√λ`
        /// counting as a singular value. When every `√λ` clears the tolerance (checked exactly
        /// with a shifted Cholesky factorization against an upper bound of `σ_max`), the Gram
        /// matrix is simply solved against by Cholesky; otherwise it is eigen-decomposed.
        /// Returns the rank.
        fn $from_gram(
            m: &SMatrix<f64, $r, NV>,
            mt: &SMatrix<f64, NV, $r>,
            rows: usize,
            tol: PinvTolerance,
            out: &mut SMatrix<f64, NV, $r>,
        ) -> usize {
            let mut gram: SMatrix<f64, $r, $r> = m * mt;
            gram = (gram + gram.transpose()) * 0.5;
            // trace ≥ λ_max, so this cut is at least the exact one.
            let cut = tol.cut(gram.trace().max(0.0).sqrt());
            if rows > 0 && solve_if_well_conditioned(&gram, rows, cut * cut, mt, out) {
                return rows;
            }
            let mut inv: SMatrix<f64, $r, $r> = SMatrix::zeros();
            let eig = SymmetricEigen::new(gram);
            let sigma_max = eig.eigenvalues.max().max(0.0).sqrt();
            let cut = tol.cut(sigma_max);
            let mut rank = 0;
            for k in 0..$r {
                let l = eig.eigenvalues[k];
                if l > 0.0 && l.sqrt() > cut {
                    rank += 1;
                    let e = eig.eigenvectors.column(k);
                    inv.ger(1.0 / l, &e, &e, 1.0);
                }
            }
            out.gemm(1.0, mt, &inv, 0.0);
            rank
        }

        /// SVD pseudo-inverse (appendix eq. 3) of a
        #[doc = concat!(stringify!($r), "-row matrix into `out`; returns its rank.")]
        /// Only the first `rows` rows may be nonzero.
        ///
        /// Computed as `mᵀ(m mᵀ)⁺` from the eigen-decomposition `m mᵀ = U Σ² Uᵀ`, which is the
        /// SVD `m = U Σ Vᵀ` without forming `V`; the tolerance applies to `σ`.
        pub fn $pinv(
            m: &SMatrix<f64, $r, NV>,
            rows: usize,
            tol: PinvTolerance,
            out: &mut SMatrix<f64, NV, $r>,
        ) -> usize {
            let mt = m.transpose();
            $from_gram(m, &mt, rows, tol, out)
        }

        /// Dynamically consistent pseudo-inverse (appendix eq. 4) `A⁻¹mᵀ(m A⁻¹ mᵀ)⁺` of a
        #[doc = concat!(stringify!($r), "-row matrix into `out`; returns its rank.")]
        /// Only the first `rows` rows may be nonzero.
        ///
        /// With `A = LᵀL` this is `L⁻¹(m L⁻¹)†`, the SVD pseudo-inverse in the metric of the mass
        /// matrix, with the same tolerance on the singular values of `m L⁻¹`. `a_inv_mt`
        /// receives `A⁻¹mᵀ`.
        pub fn $dyn_pinv(
            m: &SMatrix<f64, $r, NV>,
            rows: usize,
            mass: &MassFactor,
            tol: PinvTolerance,
            a_inv_mt: &mut SMatrix<f64, NV, $r>,
            out: &mut SMatrix<f64, NV, $r>,
        ) -> usize {
            mass.solve_transposed(m, a_inv_mt);
            $from_gram(m, a_inv_mt, rows, tol, out)
        }
    };
}

pseudo_inverses!(3, pinv3, dyn_pinv3, from_gram3);
pseudo_inverses!(12, pinv12, dyn_pinv12, from_gram12);
pseudo_inverses!(18, pinv18, dyn_pinv18, from_gram18);

#[cfg(test)]
mod tests {
    use super::*;

    const TOL: PinvTolerance = PinvTolerance {
        rcond: 1e-3,
        atol: 1e-9,
    };

    fn sample<const R: usize>(seed: u64) -> SMatrix<f64, R, NV> {
        // A small deterministic generator keeps these unit tests free of dependencies.
        let mut s = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        SMatrix::from_fn(|_, _| {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((s >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    /// An SPD matrix with the sparsity of a tree whose every body hangs from the base (the
    /// base's 6×6 block dense): what `MassFactor::new(&[0; 19])` reads.
    fn dense_spd() -> MatN {
        let b = SMatrix::<f64, NV, NV>::from_fn(|r, c| ((r * 7 + c * 3) % 11) as f64 * 0.1);
        let mut a = b * b.transpose() + MatN::identity() * 200.0;
        for r in 6..NV {
            for c in 6..NV {
                if r != c {
                    a[(r, c)] = 0.0;
                }
            }
        }
        a
    }

    #[test]
    fn tree_factor_solves_like_a_dense_cholesky() {
        let a = dense_spd();
        let mut mass = MassFactor::new(&[0; NV - 5]);
        assert!(mass.factor(&a));
        let b = SVector::<f64, NV>::from_fn(|r, _| (r as f64 * 0.37).sin());
        let mut x = b;
        mass.solve_in_place(x.as_mut_slice());
        let expected = a.cholesky().unwrap().solve(&b);
        locoman_test_support::assert_near!(x, expected, 1e-12);
        assert!(!mass.factor(&(-a)));
    }

    #[test]
    fn tree_solves_with_many_right_hand_sides_match_a_dense_cholesky() {
        // LocoMan's tree: four three-joint legs on the base, a three-joint arm on each front
        // calf. A = LᵀL for a random L with that tree's pattern.
        let mut body_parent = vec![0usize; NV - 5];
        for leg in 0..4 {
            let first = 1 + 3 * leg;
            body_parent[first] = 0;
            body_parent[first + 1] = first;
            body_parent[first + 2] = first + 1;
        }
        for (arm, calf) in [3usize, 6].into_iter().enumerate() {
            let first = 13 + 3 * arm;
            body_parent[first] = calf;
            body_parent[first + 1] = first;
            body_parent[first + 2] = first + 1;
        }
        let mut mass = MassFactor::new(&body_parent);
        let noise = sample::<NV>(5);
        let l = MatN::from_fn(|r, c| {
            if r == c {
                2.0 + noise[(r, c)].abs()
            } else {
                noise[(r, c)] * mass.pattern[(r, c)]
            }
        });
        let a = l.transpose() * l;
        assert!(mass.factor(&a));
        let m = sample::<12>(6);
        let mut out = SMatrix::<f64, NV, 12>::zeros();
        mass.solve_transposed(&m, &mut out);
        let expected = a.cholesky().unwrap().solve(&m.transpose());
        locoman_test_support::assert_near!(out, expected, 1e-10);
    }

    #[test]
    fn pinv_satisfies_the_penrose_conditions() {
        let m = sample::<3>(1);
        let mut p = SMatrix::<f64, NV, 3>::zeros();
        assert_eq!(pinv3(&m, 3, TOL, &mut p), 3);
        locoman_test_support::assert_near!(m * p * m, m, 1e-12);
        locoman_test_support::assert_near!(p * m * p, p, 1e-12);
        let mp = m * p;
        locoman_test_support::assert_near!(mp, mp.transpose(), 1e-12);
    }

    #[test]
    fn pinv_cuts_small_singular_values() {
        let mut m = sample::<12>(2);
        let r0 = m.row(0).into_owned();
        m.row_mut(5).copy_from(&r0);
        for c in 0..NV {
            m[(11, c)] = 0.0;
        }
        let mut p = SMatrix::<f64, NV, 12>::zeros();
        assert_eq!(pinv12(&m, 12, TOL, &mut p), 10);
        locoman_test_support::assert_near!(m * p * m, m, 1e-10);
    }

    #[test]
    fn dynamically_consistent_inverse_is_a_right_inverse_and_consistent() {
        let a = dense_spd();
        let mut mass = MassFactor::new(&[0; NV - 5]);
        assert!(mass.factor(&a));
        let m = sample::<3>(3);
        let (mut ait, mut d) = (
            SMatrix::<f64, NV, 3>::zeros(),
            SMatrix::<f64, NV, 3>::zeros(),
        );
        assert_eq!(dyn_pinv3(&m, 3, &mass, TOL, &mut ait, &mut d), 3);
        locoman_test_support::assert_near!(m * d, SMatrix::<f64, 3, 3>::identity(), 1e-10);
        let consistency = d.transpose() * a * (MatN::identity() - d * m);
        assert!(consistency.amax() < 1e-9, "{}", consistency.amax());
    }
}
