//! Temperature models: polynomials of the sensor temperature about a
//! reference, evaluated only inside the range they were fitted on.
//!
//! ```text
//! b(T) = b_0 + sum_{k=1..p} b_k (T - T_0)^k          (N,)
//! M(T) = M_0 + sum_{k=1..q} M_k (T - T_0)^k          (N, 3)
//! z_out = M(T) z_in + b(T)                            (raw from true)
//! z_in  = M(T)^+ (z_out - b(T))                       (compensation)
//! ```
//!
//! A temperature outside `[low, high]` is clamped to the nearer end and its
//! sample flagged (`-1` below, `+1` above, `0` inside): a cubic is never
//! extrapolated. The die temperature of a sensor that lags its thermometer is
//! [`lag_filter`], the first-order response with time constant `tau`.

use nalgebra::Matrix3;
use ndarray::{Array1, Array2, ArrayView1, ArrayView2, ArrayView3, Axis, Zip};

use crate::CoreError;

mod block;
mod chain;
mod dynamics;
mod reader;
pub use chain::{compensate_chain, compensate_chain_into, Chain, Compensation, PassSummary};
pub use dynamics::{dynamic_states, Dynamics, DynamicsState, STATES};
use reader::Reader;
pub use reader::{Lag, LagState};

/// Reference temperature and the fitted range, in the temperature's own unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// T_0, the temperature the polynomials expand about.
    pub reference: f64,
    /// Lowest temperature the model was fitted on.
    pub low: f64,
    /// Highest temperature the model was fitted on.
    pub high: f64,
}

impl Range {
    /// Check the range is finite and ordered.
    pub fn new(reference: f64, low: f64, high: f64) -> Result<Self, CoreError> {
        if !(reference.is_finite() && low.is_finite() && high.is_finite()) || low > high {
            return Err(CoreError::Parameter(format!(
                "the temperature range must be finite with low <= high; got reference \
                 {reference}, range [{low}, {high}]"
            )));
        }
        Ok(Self {
            reference,
            low,
            high,
        })
    }

    /// `(T - T_0)` of the clamped temperature, and the flag of the sample.
    #[inline]
    fn offset(&self, t: f64) -> (f64, i8) {
        // Branch-free: temperatures straddling a range end would otherwise
        // cost a mispredicted branch per sample.
        let flag = i8::from(t > self.high) - i8::from(t < self.low);
        (t.max(self.low).min(self.high) - self.reference, flag)
    }
}

/// Clamped offsets `T - T_0` (K,) and their flags (K,).
pub fn offsets(
    temperature: ArrayView1<'_, f64>,
    range: Range,
) -> Result<(Array1<f64>, Array1<i8>), CoreError> {
    check_finite(temperature)?;
    let mut dt = Array1::zeros(temperature.len());
    let mut flags = Array1::zeros(temperature.len());
    Zip::from(&mut dt)
        .and(&mut flags)
        .and(temperature)
        .for_each(|d, f, &t| (*d, *f) = range.offset(t));
    Ok((dt, flags))
}

fn check_finite(temperature: ArrayView1<'_, f64>) -> Result<(), CoreError> {
    if let Some(k) = temperature.iter().position(|v| !v.is_finite()) {
        return Err(CoreError::Parameter(format!(
            "temperature must be finite; sample {k} is {}",
            temperature[k]
        )));
    }
    Ok(())
}

/// Horner evaluation of `sum_k c[k, j] x^k` for one `x`, into `out` (m,).
#[inline]
fn horner_row(coeffs: ArrayView2<'_, f64>, x: f64, out: &mut [f64]) {
    let order = coeffs.nrows() - 1;
    for (j, o) in out.iter_mut().enumerate() {
        let mut acc = coeffs[[order, j]];
        for k in (0..order).rev() {
            acc = acc * x + coeffs[[k, j]];
        }
        *o = acc;
    }
}

/// Evaluate the polynomials `coeffs` (order + 1, m) (row k: coefficient of
/// `(T - T_0)^k`) at the clamped temperatures: values (K, m) and flags (K,).
pub fn evaluate(
    temperature: ArrayView1<'_, f64>,
    range: Range,
    coeffs: ArrayView2<'_, f64>,
) -> Result<(Array2<f64>, Array1<i8>), CoreError> {
    if coeffs.nrows() == 0 {
        return Err(CoreError::Shape(
            "coefficients must have at least one row (the value at T_0)".to_string(),
        ));
    }
    check_finite(temperature)?;
    let m = coeffs.ncols();
    let rows = coeffs.nrows();
    let flat: Vec<f64> = coeffs.iter().copied().collect();
    let k = temperature.len();
    let mut values = vec![0.0; k * m];
    let mut flags = Array1::zeros(k);
    for ((chunk, f), &t) in values
        .chunks_exact_mut(m.max(1))
        .zip(flags.iter_mut())
        .zip(temperature.iter())
    {
        let (x, flag) = range.offset(t);
        *f = flag;
        horner_flat(&flat, rows, m, x, chunk);
    }
    let values =
        Array2::from_shape_vec((k, m), values).map_err(|e| CoreError::Shape(e.to_string()))?;
    Ok((values, flags))
}

/// The bias polynomials (p + 1, N) and the matrix polynomials (q + 1, N, 3) of
/// one sensor kind.
#[derive(Debug, Clone, Copy)]
pub struct Polynomials<'a> {
    /// Row k: b_k (N,).
    pub bias: ArrayView2<'a, f64>,
    /// Slice k: M_k (N, 3).
    pub matrix: ArrayView3<'a, f64>,
}

impl Polynomials<'_> {
    /// Check the shapes: returns N, the number of sensors.
    pub fn check(&self) -> Result<usize, CoreError> {
        let n = self.bias.ncols();
        let (q1, mn, m3) = self.matrix.dim();
        if self.bias.nrows() == 0 || q1 == 0 {
            return Err(CoreError::Shape(
                "bias and matrix polynomials need at least the term at T_0".to_string(),
            ));
        }
        if mn != n || m3 != 3 || n < 3 {
            return Err(CoreError::Shape(format!(
                "matrix polynomials must be (q + 1, N, 3) with N = {n} >= 3 sensors; \
                 got ({q1}, {mn}, {m3})"
            )));
        }
        Ok(n)
    }

    /// M(dt) (N, 3) written into `m` (row-major) by Horner.
    #[inline]
    fn matrix_at(&self, dt: f64, m: &mut [f64]) {
        let q = self.matrix.dim().0 - 1;
        let n = self.bias.ncols();
        for i in 0..n {
            for j in 0..3 {
                let mut acc = self.matrix[[q, i, j]];
                for k in (0..q).rev() {
                    acc = acc * dt + self.matrix[[k, i, j]];
                }
                m[3 * i + j] = acc;
            }
        }
    }
}

/// Forward map `z_out = M(T) z_in + b(T)` with clamped temperatures: z_in
/// (K, 3), temperature (K,) -> z_out (K, N) and flags (K,).
pub fn forward(
    z_in: ArrayView2<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    range: Range,
    poly: Polynomials<'_>,
) -> Result<(Array2<f64>, Array1<i8>), CoreError> {
    let n = poly.check()?;
    let k = check_rows(z_in.dim(), 3, temperature.len(), "z_in")?;
    let (dt, flags) = offsets(temperature, range)?;
    let mut out = Array2::zeros((k, n));
    let mut m = vec![0.0; 3 * n];
    let mut b = vec![0.0; n];
    for (s, mut row) in out.axis_iter_mut(Axis(0)).enumerate() {
        poly.matrix_at(dt[s], &mut m);
        horner_row(poly.bias, dt[s], &mut b);
        for i in 0..n {
            row[i] = b[i]
                + m[3 * i] * z_in[[s, 0]]
                + m[3 * i + 1] * z_in[[s, 1]]
                + m[3 * i + 2] * z_in[[s, 2]];
        }
    }
    Ok((out, flags))
}

fn check_rows(dim: (usize, usize), cols: usize, k: usize, name: &str) -> Result<usize, CoreError> {
    if dim.1 != cols || dim.0 != k {
        return Err(CoreError::Shape(format!(
            "{name} must be (K, {cols}) with K = {k} temperatures; got ({}, {})",
            dim.0, dim.1
        )));
    }
    Ok(k)
}

/// Compensation `z_in = M(T)^+ (z_out - b(T))` with clamped temperatures:
/// z_out (K, N), temperature (K,) -> z_in (K, 3) and flags (K,).
///
/// For N = 3 the 3x3 system is solved by its adjugate (M(T) is near a scaled
/// identity, so this is as accurate as LU and several times faster per
/// sample); for N > 3 by the normal equations (M^T M) z_in = M^T (z_out - b),
/// the least-squares solution the pseudo-inverse gives for a full-rank M. A
/// singular M(T) is refused naming the sample. This is [`compensate_chain`]
/// without sensor models, offset or lag.
pub fn compensate(
    z_out: ArrayView2<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    range: Range,
    poly: Polynomials<'_>,
) -> Result<(Array2<f64>, Array1<i8>), CoreError> {
    let chain = Chain {
        range,
        poly,
        sensors: None,
        offset: 0.0,
        lag: None,
    };
    let out = compensate_chain(z_out, temperature, None, &chain)?;
    Ok((out.values, out.flags))
}

/// Horner of `rows` stacked coefficient vectors of length `m` (row-major) at x.
#[inline]
fn horner_flat(c: &[f64], rows: usize, m: usize, x: f64, out: &mut [f64]) {
    out.copy_from_slice(&c[(rows - 1) * m..rows * m]);
    for k in (0..rows - 1).rev() {
        let row = &c[k * m..(k + 1) * m];
        for (o, &ck) in out.iter_mut().zip(row) {
            *o = *o * x + ck;
        }
    }
}

/// For M (N, 3) row-major: the matrix that maps the residual to z_in: M^-1
/// for N = 3 (adjugate over determinant), (M^T M)^-1 for N > 3 (then applied
/// to M^T (z_out - b)).
fn left_inverse(m: &[f64], n: usize, sample: usize) -> Result<Matrix3<f64>, CoreError> {
    let singular = || {
        CoreError::Parameter(format!(
            "M(T) is singular at sample {sample}: the temperature model cannot be inverted there"
        ))
    };
    let a = if n == 3 {
        Matrix3::from_row_slice(m)
    } else {
        let mut a = Matrix3::zeros();
        for i in 0..n {
            for r in 0..3 {
                for c in 0..3 {
                    a[(r, c)] += m[3 * i + r] * m[3 * i + c];
                }
            }
        }
        a
    };
    let adj = Matrix3::new(
        a[(1, 1)] * a[(2, 2)] - a[(1, 2)] * a[(2, 1)],
        a[(0, 2)] * a[(2, 1)] - a[(0, 1)] * a[(2, 2)],
        a[(0, 1)] * a[(1, 2)] - a[(0, 2)] * a[(1, 1)],
        a[(1, 2)] * a[(2, 0)] - a[(1, 0)] * a[(2, 2)],
        a[(0, 0)] * a[(2, 2)] - a[(0, 2)] * a[(2, 0)],
        a[(0, 2)] * a[(1, 0)] - a[(0, 0)] * a[(1, 2)],
        a[(1, 0)] * a[(2, 1)] - a[(1, 1)] * a[(2, 0)],
        a[(0, 1)] * a[(2, 0)] - a[(0, 0)] * a[(2, 1)],
        a[(0, 0)] * a[(1, 1)] - a[(0, 1)] * a[(1, 0)],
    );
    let det = a[(0, 0)] * adj[(0, 0)] + a[(0, 1)] * adj[(1, 0)] + a[(0, 2)] * adj[(2, 0)];
    // Relative test against the Hadamard bound |det| <= prod of the row norms,
    // squared so that the hot loop takes no square roots.
    let bound: f64 = (0..3)
        .map(|r| a[(r, 0)] * a[(r, 0)] + a[(r, 1)] * a[(r, 1)] + a[(r, 2)] * a[(r, 2)])
        .product();
    if !(det.is_finite() && bound > 0.0 && det * det > 1e-24 * bound) {
        return Err(singular());
    }
    Ok(adj * (1.0 / det))
}

/// Die temperature of a sensor that follows its thermometer with time
/// constant `tau` (s): `dT_die/dt = (T - T_die) / tau`, started at `T[0]`.
///
/// The thermometer reading is taken as linear between samples, so the
/// response is exact for a piecewise-linear T and independent of the sample
/// spacing (bursts with gaps are fine). `tau = 0` returns T itself.
/// `initial` is the die temperature at `t[0]` (default `T[0]`): a stream
/// processed in chunks passes the last die temperature of the previous chunk
/// with that chunk's last sample prepended.
pub fn lag_filter(
    t: ArrayView1<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    tau: f64,
    initial: Option<f64>,
) -> Result<Array1<f64>, CoreError> {
    if t.len() != temperature.len() {
        return Err(CoreError::Shape(format!(
            "t and temperature must have the same length; got {} and {}",
            t.len(),
            temperature.len()
        )));
    }
    if !(tau.is_finite() && tau >= 0.0) {
        return Err(CoreError::Parameter(format!(
            "the thermal time constant tau must be finite and >= 0 s; got {tau}"
        )));
    }
    let mut out = Array1::zeros(t.len());
    if t.is_empty() {
        return Ok(out);
    }
    // The reader refuses a non-finite reading after the first.
    check_finite(if tau == 0.0 {
        temperature
    } else {
        temperature.slice(ndarray::s![..1])
    })?;
    if tau == 0.0 {
        out.assign(&temperature);
        return Ok(out);
    }
    let y = initial.unwrap_or(temperature[0]);
    if !y.is_finite() {
        return Err(CoreError::Parameter(format!(
            "the initial die temperature must be finite; got {y}"
        )));
    }
    out[0] = y;
    // The reader of the compensation passes, in the runs a pass from the
    // start of the stream takes (the first sample, then runs of
    // `reader::RUN` from sample 0): the same bits as the pass.
    let (t_std, temp_std) = (t.as_standard_layout(), temperature.as_standard_layout());
    let (times, temps) = (
        t_std.as_slice().unwrap_or(&[]),
        temp_std.as_slice().unwrap_or(&[]),
    );
    let state = LagState {
        t: times[0],
        temperature: temps[0],
        die: y,
    };
    let unbounded = Range {
        reference: 0.0,
        low: f64::NEG_INFINITY,
        high: f64::INFINITY,
    };
    let lag = Lag {
        tau,
        state: Some(state),
    };
    let mut reader = Reader::new(temps, times, 0.0, unbounded, Some(lag));
    let die = out.as_slice_mut().expect("a new array is contiguous");
    let mut s0 = 1;
    while s0 < die.len() {
        let end = ((s0 / reader::RUN + 1) * reader::RUN).min(die.len());
        reader.dies(s0, &mut die[s0..end])?;
        s0 = end;
    }
    Ok(out)
}

/// Sums of one group of samples that a polynomial fit needs: for `x` the
/// scaled temperature and `z` (K, N) the outputs, per group g,
/// `power[g, j] = sum x^j` (j = 0..2p), `cross[g, j, i] = sum x^j z_i`
/// (j = 0..p), `square[g, i] = sum z_i^2`.
#[derive(Debug, Clone)]
pub struct Moments {
    /// (G, 2p + 1).
    pub power: Array2<f64>,
    /// (G, p + 1, N).
    pub cross: ndarray::Array3<f64>,
    /// (G, N).
    pub square: Array2<f64>,
}

/// Accumulate [`Moments`] of the samples by group in one pass.
pub fn moments(
    x: ArrayView1<'_, f64>,
    z: ArrayView2<'_, f64>,
    group: ArrayView1<'_, i64>,
    n_groups: usize,
    order: usize,
) -> Result<Moments, CoreError> {
    let (k, n) = z.dim();
    if x.len() != k || group.len() != k {
        return Err(CoreError::Shape(format!(
            "x and group must have K = {k} values (rows of z); got {} and {}",
            x.len(),
            group.len()
        )));
    }
    let mut power = Array2::zeros((n_groups, 2 * order + 1));
    let mut cross = ndarray::Array3::zeros((n_groups, order + 1, n));
    let mut square = Array2::zeros((n_groups, n));
    let mut pw = vec![0.0; 2 * order + 1];
    for s in 0..k {
        let g = group[s];
        if g < 0 || g as usize >= n_groups {
            return Err(CoreError::Parameter(format!(
                "group[{s}] = {g} is outside 0..{n_groups}"
            )));
        }
        let g = g as usize;
        let mut p = 1.0;
        for v in pw.iter_mut() {
            *v = p;
            p *= x[s];
        }
        for (j, v) in pw.iter().enumerate() {
            power[[g, j]] += v;
        }
        for i in 0..n {
            let zi = z[[s, i]];
            square[[g, i]] += zi * zi;
            for j in 0..=order {
                cross[[g, j, i]] += pw[j] * zi;
            }
        }
    }
    Ok(Moments {
        power,
        cross,
        square,
    })
}

#[cfg(test)]
mod tests;

#[cfg(test)]
mod block_tests;
