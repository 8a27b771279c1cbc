//! One Gaussian in square-root information form (SRIF), the numerical heart of
//! the calibration filter ([`super::kalman`]).
//!
//! `R x = y` with `R` upper triangular and `R^T R = P^-1`. A measurement is one
//! Givens sweep that folds the row `[h^T/sigma | z/sigma]` into `[R | y]`: a QR
//! update of the least-squares problem itself, so a diffuse start (`R = 0`) with
//! no process noise *is* the QR least-squares solution and a state the data has
//! not determined keeps a zero pivot. The sweep also yields the normalised
//! innovation. The random-walk time update is an orthogonal triangularisation
//! of `[[Q^-1/2, 0, 0], [-R, R, y]]`. Several right-hand sides (`m` columns of
//! `y`) can share one `R`.

use ndarray::Array2;

use crate::CoreError;

/// One Gaussian in square-root information form, `R x = y`, `R` (n, n) upper
/// triangular, `y` (n, m): `m` right-hand sides sharing the same `R`.
#[derive(Debug, Clone)]
pub(crate) struct Srif {
    /// Number of states.
    pub(crate) n: usize,
    /// Number of right-hand sides.
    pub(crate) m: usize,
    /// R (n, n) row-major, upper triangular.
    pub(crate) r: Vec<f64>,
    /// y (n, m) row-major.
    pub(crate) y: Vec<f64>,
}

impl Srif {
    pub(crate) fn diffuse(n: usize, m: usize) -> Srif {
        Srif {
            n,
            m,
            r: vec![0.0; n * n],
            y: vec![0.0; n * m],
        }
    }

    /// From a prior covariance `cov` (n, n) and the means of the `m` columns
    /// (`mean[l]`, each n long): `R = S^-1` with `S` the upper-triangular factor
    /// `cov = S S^T`, and `y = R mean`.
    pub(crate) fn from_prior(
        cov: &Array2<f64>,
        means: &[Vec<f64>],
        what: &str,
    ) -> Result<Srif, CoreError> {
        let n = cov.nrows();
        // Upper-triangular factor by a Cholesky of the order-reversed matrix.
        let rev = nalgebra::DMatrix::from_fn(n, n, |i, j| cov[[n - 1 - i, n - 1 - j]]);
        let chol = rev.cholesky().ok_or_else(|| {
            CoreError::Parameter(format!(
                "{what} is not positive definite (its Cholesky factorisation fails): \
                 give a symmetric positive-definite covariance, or no prior (diffuse)"
            ))
        })?;
        let l = chol.l();
        let s = nalgebra::DMatrix::from_fn(n, n, |i, j| l[(n - 1 - i, n - 1 - j)]);
        let ident = nalgebra::DMatrix::<f64>::identity(n, n);
        let rinv = s.solve_upper_triangular(&ident).ok_or_else(|| {
            CoreError::Parameter(format!(
                "{what} is singular: give a positive-definite covariance"
            ))
        })?;
        if rinv.iter().any(|v| !v.is_finite()) {
            return Err(CoreError::Parameter(format!(
                "{what} is too close to singular to be inverted"
            )));
        }
        let m = means.len();
        let mut out = Srif::diffuse(n, m);
        for i in 0..n {
            for j in i..n {
                out.r[i * n + j] = rinv[(i, j)];
            }
            for (c, mean) in means.iter().enumerate() {
                out.y[i * m + c] = (i..n).map(|j| rinv[(i, j)] * mean[j]).sum();
            }
        }
        Ok(out)
    }

    /// Fold the row `[a | b]` in (Givens sweep). On return `b` holds the
    /// residuals (normalised innovations in the units of the row) and `a` is zero.
    #[inline]
    pub(crate) fn measure(&mut self, a: &mut [f64], b: &mut [f64]) {
        let (n, m) = (self.n, self.m);
        for j in 0..n {
            let x = a[j];
            if x == 0.0 {
                continue;
            }
            let p = self.r[j * n + j];
            let rho = (p * p + x * x).sqrt();
            let inv = 1.0 / rho;
            let (c, s) = (p * inv, x * inv);
            self.r[j * n + j] = rho;
            let row = &mut self.r[j * n + j + 1..j * n + n];
            for (rk, ak) in row.iter_mut().zip(&mut a[j + 1..n]) {
                let (u, v) = (*rk, *ak);
                *rk = c * u + s * v;
                *ak = c * v - s * u;
            }
            let yrow = &mut self.y[j * m..j * m + m];
            for (yl, bl) in yrow.iter_mut().zip(b.iter_mut()) {
                let (u, v) = (*yl, *bl);
                *yl = c * u + s * v;
                *bl = c * v - s * u;
            }
        }
    }

    /// Random-walk time update `x <- x + w`, `w_j ~ N(0, 1/inv_std_j^2)` on the
    /// states `idx`, one state at a time (the variances add, so the order does
    /// not matter). For state `j` the stacked system is
    /// `[[inv_std, 0 | 0], [-R[:, j], R | y]]`; rotating the top row against
    /// rows `j, j-1, ..., 0` of `R` (bottom up) zeroes the `w` column while `R`
    /// stays upper triangular (row `i` only mixes with rows below it). The top
    /// row, the only one left holding `w`, is then dropped.
    pub(crate) fn time_update(&mut self, idx: &[usize], inv_std: &[f64], top: &mut Vec<f64>) {
        let (n, m) = (self.n, self.m);
        for (&j, &s0) in idx.iter().zip(inv_std) {
            // top = [x part (n) | rhs (m)]; its w entry is `tw`.
            top.clear();
            top.resize(n + m, 0.0);
            let mut tw = s0;
            for i in (0..=j).rev() {
                let a = -self.r[i * n + j];
                if a == 0.0 {
                    continue;
                }
                let rho = (tw * tw + a * a).sqrt();
                let inv = 1.0 / rho;
                let (c, s) = (tw * inv, a * inv);
                tw = rho;
                let (tx, ty) = top.split_at_mut(n);
                for (t, l) in tx[i..].iter_mut().zip(&mut self.r[i * n + i..i * n + n]) {
                    let (u, v) = (*t, *l);
                    *t = c * u + s * v;
                    *l = c * v - s * u;
                }
                for (t, l) in ty.iter_mut().zip(&mut self.y[i * m..i * m + m]) {
                    let (u, v) = (*t, *l);
                    *t = c * u + s * v;
                    *l = c * v - s * u;
                }
            }
        }
    }

    pub(crate) fn pivots_positive(&self) -> bool {
        (0..self.n).all(|j| self.r[j * self.n + j] > 0.0)
    }

    /// The first pivot or right-hand side that is not finite, or a pivot that is
    /// no longer positive once `determined`.
    pub(crate) fn health(&self, determined: bool) -> Option<String> {
        let n = self.n;
        for j in 0..n {
            let d = self.r[j * n + j];
            if !d.is_finite() || (determined && d <= 0.0) {
                return Some(format!("pivot {j} of the information square root is {d}"));
            }
        }
        if self.r.iter().chain(&self.y).any(|v| !v.is_finite()) {
            return Some("the information square root holds a non-finite value".to_string());
        }
        None
    }

    /// States whose pivot is negligible against its column (not determined by
    /// the data so far: zero information, or a combination of earlier states).
    pub(crate) fn weak_pivots(&self) -> Vec<usize> {
        let n = self.n;
        (0..n)
            .filter(|&j| {
                let col: f64 = (0..=j)
                    .map(|i| self.r[i * n + j].powi(2))
                    .sum::<f64>()
                    .sqrt();
                let d = self.r[j * n + j];
                d.is_nan() || d <= 1e-10 * col
            })
            .collect()
    }

    /// `R^-1` (upper triangular, row-major), or None when a pivot is zero.
    pub(crate) fn r_inverse(&self) -> Option<Vec<f64>> {
        let n = self.n;
        if !self.pivots_positive() {
            return None;
        }
        let mut inv = vec![0.0; n * n];
        // Column by column: solve R x = e_c by back substitution.
        for c in 0..n {
            for i in (0..=c).rev() {
                let mut s = if i == c { 1.0 } else { 0.0 };
                for k in i + 1..=c {
                    s -= self.r[i * n + k] * inv[k * n + c];
                }
                inv[i * n + c] = s / self.r[i * n + i];
            }
        }
        Some(inv)
    }

    /// `x = R^-1 y` (n, m) row-major and `R^-1`, or None when a pivot is zero.
    pub(crate) fn solve(&self) -> Option<(Vec<f64>, Vec<f64>)> {
        let (n, m) = (self.n, self.m);
        let inv = self.r_inverse()?;
        let mut x = vec![0.0; n * m];
        for i in 0..n {
            for l in 0..m {
                x[i * m + l] = (i..n).map(|k| inv[i * n + k] * self.y[k * m + l]).sum();
            }
        }
        Some((x, inv))
    }
}
