//! Compensation with a temperature model in one pass over the samples: the
//! thermometer reading (offset to the model's unit), the die temperature of a
//! lagged sensor, the clamped offset `T - T_0` and its flag, `b(T)` by Horner,
//! each sensor's own inverse (quantization, nonlinearity, dead zone) with the
//! bias `b_i(T)` joined to the sensor's, and `M(T)^+`:
//!
//! ```text
//! u_i  = sensor_i^-1(z_out,i ; bias = bias_i + b_i(T))     (or z_out,i - b_i(T))
//! z_in = M(T)^+ u
//! ```
//!
//! the chain of the constant compensation with `M`, `b` replaced by `M(T)`,
//! `b(T)`. Nothing per sample is materialised: for N = 3 the adjugate and the
//! determinant of `M(T)` are themselves polynomials in `T - T_0` (degrees 2q
//! and 3q), expanded once per call, so a sample costs a few Horner steps and
//! one division.

use ndarray::{Array1, Array2, ArrayView1, ArrayView2};

use super::block::{compensate3, singular, Model3, BLOCK, TRIAD};
use super::reader::{Lag, LagState, Reader};
use super::{check_rows, horner_flat, left_inverse, Polynomials, Range};
use crate::models::sensor::Sensor;
use crate::CoreError;

/// What one compensation pass needs besides the samples.
#[derive(Debug, Clone, Copy)]
pub struct Chain<'a> {
    /// T_0 and the fitted range.
    pub range: Range,
    /// b(T) and M(T).
    pub poly: Polynomials<'a>,
    /// The sensors' own inverses (their own bias; b_i(T) is added), or None.
    pub sensors: Option<&'a [Sensor]>,
    /// Added to every reading to put it in the model's unit (e.g. -273.15 for K to deg C).
    pub offset: f64,
    /// The thermal lag, or None.
    pub lag: Option<Lag>,
}

/// The compensated inputs (K, 3), the range flags (K,) and their counts and,
/// with a lag, the state to continue from.
#[derive(Debug, Clone)]
pub struct Compensation {
    /// z_in, (K, 3).
    pub values: Array2<f64>,
    /// -1 below the fitted range, +1 above (clamped), 0 inside, (K,).
    pub flags: Array1<i8>,
    /// The last sample of the lag (None without a lag or without samples).
    pub lag: Option<LagState>,
    /// Samples clamped at the low end (flag -1).
    pub below: usize,
    /// Samples clamped at the high end (flag +1).
    pub above: usize,
}

/// Product of two polynomials (coefficients from the constant term up).
fn poly_mul(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, x) in a.iter().enumerate() {
        for (j, y) in b.iter().enumerate() {
            out[i + j] += x * y;
        }
    }
    out
}

fn poly_sub(a: &[f64], b: &[f64]) -> Vec<f64> {
    a.iter().zip(b).map(|(x, y)| x - y).collect()
}

/// The adjugate (rows 2q + 1 of 9, row-major by power) and determinant
/// (3q + 1) of the 3x3 matrix polynomial `matrix` (rows q + 1 of 9).
fn adjugate_polynomials(matrix: &[f64], rows: usize) -> (Vec<f64>, Vec<f64>) {
    let m =
        |i: usize, j: usize| -> Vec<f64> { (0..rows).map(|k| matrix[k * 9 + 3 * i + j]).collect() };
    let cof = |a: (usize, usize), b: (usize, usize), c: (usize, usize), d: (usize, usize)| {
        poly_sub(
            &poly_mul(&m(a.0, a.1), &m(b.0, b.1)),
            &poly_mul(&m(c.0, c.1), &m(d.0, d.1)),
        )
    };
    // The same cofactors as `inverse3`.
    let adj = [
        cof((1, 1), (2, 2), (1, 2), (2, 1)),
        cof((0, 2), (2, 1), (0, 1), (2, 2)),
        cof((0, 1), (1, 2), (0, 2), (1, 1)),
        cof((1, 2), (2, 0), (1, 0), (2, 2)),
        cof((0, 0), (2, 2), (0, 2), (2, 0)),
        cof((0, 2), (1, 0), (0, 0), (1, 2)),
        cof((1, 0), (2, 1), (1, 1), (2, 0)),
        cof((0, 1), (2, 0), (0, 0), (2, 1)),
        cof((0, 0), (1, 1), (0, 1), (1, 0)),
    ];
    let deg2 = 2 * rows - 1;
    let mut flat = vec![0.0; deg2 * 9];
    for (e, p) in adj.iter().enumerate() {
        for (k, v) in p.iter().enumerate() {
            flat[k * 9 + e] = *v;
        }
    }
    let mut det = vec![0.0; 3 * rows - 2];
    for (j, a) in [(0, 0), (0, 1), (0, 2)].iter().zip([0usize, 3, 6]) {
        for (k, v) in poly_mul(&m(j.0, j.1), &adj[a]).iter().enumerate() {
            det[k] += v;
        }
    }
    (flat, det)
}

/// The smallest Hadamard bound (product of the squared row norms of M(x))
/// over the clamped offsets: `det^2 <= 1e-24 bound` marks M(T) singular.
fn least_bound(matrix: &[f64], rows: usize, n: usize, range: Range) -> f64 {
    let points = if rows == 1 { 1 } else { 65 };
    let (lo, hi) = (range.low - range.reference, range.high - range.reference);
    let mut m = vec![0.0; 3 * n];
    let mut least = f64::INFINITY;
    for g in 0..points {
        let x = if points == 1 {
            0.0
        } else {
            lo + (hi - lo) * g as f64 / (points - 1) as f64
        };
        horner_flat(matrix, rows, 3 * n, x, &mut m);
        let bound: f64 = if n == 3 {
            m.chunks_exact(3)
                .map(|r| r[0] * r[0] + r[1] * r[1] + r[2] * r[2])
                .product()
        } else {
            // Rows of M^T M.
            (0..3)
                .map(|r| {
                    (0..3)
                        .map(|c| {
                            let v: f64 = m.chunks_exact(3).map(|row| row[r] * row[c]).sum();
                            v * v
                        })
                        .sum::<f64>()
                })
                .product()
        };
        least = least.min(bound);
    }
    least
}

/// The N = 3 polynomials side by side, rows from the constant term up, each
/// padded with leading zeros to the largest degree (which Horner passes
/// through exactly).
fn triad_coefficients(bias: &[f64], pb: usize, matrix: &[f64], pq: usize) -> Vec<[f64; TRIAD]> {
    let (adj, det) = adjugate_polynomials(matrix, pq);
    let rows = pb.max(det.len());
    let mut coef = vec![[0.0f64; TRIAD]; rows];
    for (k, row) in coef.iter_mut().enumerate() {
        if k < pb {
            row[..3].copy_from_slice(&bias[3 * k..3 * k + 3]);
        }
        if k < 2 * pq - 1 {
            row[3..12].copy_from_slice(&adj[9 * k..9 * k + 9]);
        }
        if k < det.len() {
            row[12] = det[k];
        }
    }
    coef
}

/// The numbers of flags -1 and +1: the counts a stream keeps, here where
/// they cost one pass over bytes (numpy's would take two passes and two
/// temporaries). Byte counters per run of 255 flags, so that the sums stay
/// in vector registers of bytes (-1 is 0xff: its top bit and low bit are
/// set, +1 has only the low bit).
fn count_flags(flags: &[i8]) -> (usize, usize) {
    let (mut below, mut clamped) = (0usize, 0usize);
    for run in flags.chunks(255) {
        let (mut b, mut n) = (0u8, 0u8);
        for &f in run {
            b += (f as u8) >> 7;
            n += (f as u8) & 1;
        }
        below += usize::from(b);
        clamped += usize::from(n);
    }
    (below, clamped - below)
}

/// What a pass leaves besides its outputs: the lag state to continue from and
/// the counts of the flags.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PassSummary {
    /// The last sample of the lag (None without a lag or without samples).
    pub lag: Option<LagState>,
    /// Samples clamped at the low end (flag -1).
    pub below: usize,
    /// Samples clamped at the high end (flag +1).
    pub above: usize,
}

/// Compensate `z_out` (K, N) read at `temperature` (K,) with `chain`; `t`
/// (K,) s is required by a lag. Returns z_in (K, 3), the flags and the lag state.
pub fn compensate_chain(
    z_out: ArrayView2<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    t: Option<ArrayView1<'_, f64>>,
    chain: &Chain<'_>,
) -> Result<Compensation, CoreError> {
    let k = z_out.nrows();
    let mut out = vec![0.0; 3 * k];
    let mut flags = vec![0i8; k];
    let summary = compensate_chain_into(z_out, temperature, t, chain, &mut out, &mut flags)?;
    let values =
        Array2::from_shape_vec((k, 3), out).map_err(|e| CoreError::Shape(e.to_string()))?;
    Ok(Compensation {
        values,
        flags: Array1::from_vec(flags),
        lag: summary.lag,
        below: summary.below,
        above: summary.above,
    })
}

/// [`compensate_chain`] into the caller's z_in `out` (K x 3, row-major) and
/// range flags `flags` (K,) (a binding hands over memory of its own allocator).
pub fn compensate_chain_into(
    z_out: ArrayView2<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    t: Option<ArrayView1<'_, f64>>,
    chain: &Chain<'_>,
    out: &mut [f64],
    flags: &mut [i8],
) -> Result<PassSummary, CoreError> {
    let n = chain.poly.check()?;
    let k = check_rows(z_out.dim(), n, temperature.len(), "z_out")?;
    if out.len() != 3 * k || flags.len() != k {
        return Err(CoreError::Shape(format!(
            "the outputs of {k} samples are (K, 3) and (K,); got {} values and {} flags",
            out.len(),
            flags.len()
        )));
    }
    if let Some(sensors) = chain.sensors {
        if sensors.len() != n {
            return Err(CoreError::Shape(format!(
                "one sensor model per sensor: {n}; got {}",
                sensors.len()
            )));
        }
    }
    if !chain.offset.is_finite() {
        return Err(CoreError::Parameter(format!(
            "the temperature offset must be finite; got {}",
            chain.offset
        )));
    }
    let t_std = t.as_ref().map(|v| v.as_standard_layout());
    if let Some(lag) = chain.lag {
        if !(lag.tau.is_finite() && lag.tau > 0.0) {
            return Err(CoreError::Parameter(format!(
                "the thermal time constant tau must be finite and > 0 s; got {}",
                lag.tau
            )));
        }
        match &t_std {
            Some(v) if v.len() == k => {}
            _ => {
                return Err(CoreError::Shape(format!(
                    "a thermal lag needs the time stamps t, (K,) = ({k},)"
                )))
            }
        }
    }
    let z_std = z_out.as_standard_layout();
    let z = z_std.as_slice().unwrap_or(&[]);
    let temp_std = temperature.as_standard_layout();
    let mut reader = Reader::new(
        temp_std.as_slice().unwrap_or(&[]),
        t_std.as_ref().and_then(|v| v.as_slice()).unwrap_or(&[]),
        chain.offset,
        chain.range,
        chain.lag,
    );
    let bias: Vec<f64> = chain.poly.bias.iter().copied().collect();
    let matrix: Vec<f64> = chain.poly.matrix.iter().copied().collect();
    let (pb, pq) = (chain.poly.bias.nrows(), chain.poly.matrix.dim().0);
    let thr2 = 1e-24 * least_bound(&matrix, pq, n, chain.range);
    let sensors = chain.sensors;
    if n == 3 {
        let coef = triad_coefficients(&bias, pb, &matrix, pq);
        let (adj, det) = (&coef[0][3..12], coef[0][TRIAD - 1]);
        if pq == 1 && k > 0 && !(det.is_finite() && det * det > thr2) {
            return Err(singular(0));
        }
        let adj: [f64; 9] = std::array::from_fn(|e| adj[e]);
        let inv_det = 1.0 / det;
        // Everything that does not depend on the sample, once per call.
        let c: Vec<[f64; 3]>;
        let bias_rows: Vec<[f64; 3]>;
        let model = match (pq, sensors) {
            (1, None) => {
                let inv: [f64; 9] = std::array::from_fn(|e| adj[e] * inv_det);
                c = bias
                    .chunks_exact(3)
                    .map(|b| {
                        std::array::from_fn(|r| {
                            inv[3 * r] * b[0] + inv[3 * r + 1] * b[1] + inv[3 * r + 2] * b[2]
                        })
                    })
                    .collect();
                Model3::Affine { inv, c: &c }
            }
            (1, Some(sensors)) => {
                // Leading zero rows of b(T) pass through Horner exactly: skip them.
                let rows = (0..coef.len())
                    .rev()
                    .find(|&r| coef[r][..3] != [0.0; 3])
                    .unwrap_or(0)
                    + 1;
                bias_rows = coef[..rows].iter().map(|r| [r[0], r[1], r[2]]).collect();
                Model3::BiasOnly {
                    bias: &bias_rows,
                    adj,
                    inv_det,
                    sensors,
                }
            }
            _ => Model3::General {
                coef: &coef,
                bias_rows: pb,
                matrix_rows: pq,
                thr2,
                sensors,
            },
        };
        compensate3(z, out, flags, &model, &mut reader)?;
    } else {
        // N > 3: the least-squares inverse (M^T M)^-1 M^T, refreshed when T
        // changes; the temperatures read a block at a time, as for N = 3.
        let mut m = vec![0.0; 3 * n];
        let mut e = vec![0.0; n];
        let mut inv = nalgebra::Matrix3::zeros();
        let mut last_x = f64::NAN;
        let mut xs = [0.0f64; BLOCK];
        for (blk, ((zb, ob), fb)) in z
            .chunks(n * BLOCK)
            .zip(out.chunks_mut(3 * BLOCK))
            .zip(flags.chunks_mut(BLOCK))
            .enumerate()
        {
            let s0 = blk * BLOCK;
            reader.block(s0, &mut xs[..fb.len()], fb)?;
            for (l, (zrow, orow)) in zb.chunks_exact(n).zip(ob.chunks_exact_mut(3)).enumerate() {
                let x = xs[l];
                horner_flat(&bias, pb, n, x, &mut e);
                for (i, (ei, zi)) in e.iter_mut().zip(zrow).enumerate() {
                    *ei = match sensors {
                        None => zi - *ei,
                        Some(sn) => sn[i].input_with_bias(*zi, sn[i].params().bias + *ei),
                    };
                }
                if x.to_bits() != last_x.to_bits() {
                    horner_flat(&matrix, pq, 3 * n, x, &mut m);
                    inv = left_inverse(&m, n, s0 + l)?;
                    last_x = x;
                }
                let mut r = nalgebra::Vector3::zeros();
                for (row, ei) in m.chunks_exact(3).zip(&e) {
                    r[0] += row[0] * ei;
                    r[1] += row[1] * ei;
                    r[2] += row[2] * ei;
                }
                let v = inv * r;
                orow.copy_from_slice(v.as_slice());
            }
        }
    }
    let (below, above) = count_flags(flags);
    Ok(PassSummary {
        lag: reader.last_lag(),
        below,
        above,
    })
}
