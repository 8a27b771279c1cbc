//! One sensing axis: the sensor-level systematic errors of docs/model.md section 1.
//!
//! Forward map, true input `x` -> output `y`, in this order:
//!
//! 1. dead zone of half-width `d`:  `u = 0` if `|x| <= d`, else `u = x - d sign(x)`
//!    (the continuous dead zone: the output resumes from zero at the zone's edge);
//! 2. scale factor with sign asymmetry and nonlinearity:
//!    `v = g(u) u + k2 u^2 + k3 u^3`, `g(u) = 1 + s + a/2` for `u > 0`,
//!    `1 + s - a/2` for `u < 0` (so `a` is the gain difference between positive and
//!    negative inputs);
//! 3. bias: `w = v + b`;
//! 4. saturation: `w` clipped to `[-r, r]`;
//! 5. quantization to multiples of the step `q` (if `q > 0`), either each sample on
//!    its own ([`Quantizer::Independent`]) or the running integral
//!    ([`Quantizer::Accumulating`]).
//!
//! The inverse undoes 4..1 wherever the map is one-to-one. The quantization error
//! of a single sample is bounded by `q/2`; that of the running sum of an
//! accumulating quantizer is bounded by `q/2` for ever.

use ndarray::{ArrayD, ArrayViewD, Axis, Zip};

use crate::CoreError;

/// How the output is digitised.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Quantizer {
    /// Sample-by-sample A/D conversion: every sample is rounded on its own.
    Independent,
    /// Frequency / pulse-count output: the running integral is quantized and the
    /// residual is carried to the next sample.
    Accumulating,
}

impl std::str::FromStr for Quantizer {
    type Err = CoreError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "independent" => Ok(Quantizer::Independent),
            "accumulating" => Ok(Quantizer::Accumulating),
            other => Err(CoreError::Parameter(format!(
                "quantizer must be 'independent' or 'accumulating'; got {other:?}"
            ))),
        }
    }
}

/// Parameters of one sensing axis. Units are those of the output (the scale
/// factor, asymmetry are relative; k2 is 1/unit, k3 is 1/unit^2).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorParams {
    /// Output at zero input.
    pub bias: f64,
    /// Relative gain deviation `s` (0 = nominal gain 1).
    pub scale_factor: f64,
    /// Gain difference between positive and negative inputs, `a`.
    pub asymmetry: f64,
    /// Second-order nonlinearity coefficient.
    pub k2: f64,
    /// Third-order nonlinearity coefficient.
    pub k3: f64,
    /// Half-width `d >= 0` of the dead zone, in input units.
    pub dead_zone: f64,
    /// Quantization step `q >= 0` (0: no quantization).
    pub quantum: f64,
    /// Output range `r > 0` (infinite: no saturation).
    pub saturation: f64,
}

impl Default for SensorParams {
    fn default() -> Self {
        SensorParams {
            bias: 0.0,
            scale_factor: 0.0,
            asymmetry: 0.0,
            k2: 0.0,
            k3: 0.0,
            dead_zone: 0.0,
            quantum: 0.0,
            saturation: f64::INFINITY,
        }
    }
}

/// A validated sensor model with its monotonic range precomputed.
#[derive(Debug, Clone, Copy)]
pub struct Sensor {
    p: SensorParams,
    gain_pos: f64,
    gain_neg: f64,
    /// Largest `u >= 0` up to which the nonlinearity increases (may be +inf).
    u_max: f64,
    /// Smallest `u <= 0` from which the nonlinearity increases (may be -inf).
    u_min: f64,
    /// Image of the monotonic range: `nonlinearity(u_min..u_max)`.
    v_min: f64,
    v_max: f64,
}

/// Smallest positive root of `c0 + c1 t + c2 t^2` (t > 0), or +inf if none.
fn first_positive_root(c0: f64, c1: f64, c2: f64) -> f64 {
    if c2 == 0.0 {
        if c1 < 0.0 {
            return -c0 / c1;
        }
        return f64::INFINITY;
    }
    let disc = c1 * c1 - 4.0 * c2 * c0;
    if disc < 0.0 {
        return f64::INFINITY;
    }
    let sq = disc.sqrt();
    // Numerically stable pair of roots.
    let qq = -0.5 * (c1 + c1.signum() * sq);
    let mut roots = [qq / c2, if qq != 0.0 { c0 / qq } else { f64::NAN }];
    roots.sort_by(|a, b| a.partial_cmp(b).unwrap_or(std::cmp::Ordering::Equal));
    roots
        .into_iter()
        .find(|r| r.is_finite() && *r > 0.0)
        .unwrap_or(f64::INFINITY)
}

impl Sensor {
    /// Validate the parameters: all finite (saturation may be +inf), widths
    /// non-negative, and a positive gain on both sides of zero.
    pub fn new(p: SensorParams) -> Result<Self, CoreError> {
        let finite = [
            ("bias", p.bias),
            ("scale_factor", p.scale_factor),
            ("asymmetry", p.asymmetry),
            ("k2", p.k2),
            ("k3", p.k3),
            ("dead_zone", p.dead_zone),
            ("quantum", p.quantum),
        ];
        for (name, v) in finite {
            if !v.is_finite() {
                return Err(CoreError::Parameter(format!(
                    "{name} must be a finite number; got {v}"
                )));
            }
        }
        if p.dead_zone < 0.0 || p.quantum < 0.0 {
            return Err(CoreError::Parameter(format!(
                "dead_zone and quantum must be >= 0; got dead_zone={}, quantum={}",
                p.dead_zone, p.quantum
            )));
        }
        if p.saturation.is_nan() || p.saturation <= 0.0 {
            return Err(CoreError::Parameter(format!(
                "saturation must be > 0 (use inf for none); got {}",
                p.saturation
            )));
        }
        let gain_pos = 1.0 + p.scale_factor + 0.5 * p.asymmetry;
        let gain_neg = 1.0 + p.scale_factor - 0.5 * p.asymmetry;
        if gain_pos <= 0.0 || gain_neg <= 0.0 {
            return Err(CoreError::Parameter(format!(
                "the gain 1 + scale_factor +/- asymmetry/2 must be positive on both sides; \
                 got {gain_pos} (positive inputs) and {gain_neg} (negative inputs)"
            )));
        }
        // f'(u) = g + 2 k2 u + 3 k3 u^2 must stay positive: the first root on each
        // side bounds the range where the map is one-to-one.
        let u_max = first_positive_root(gain_pos, 2.0 * p.k2, 3.0 * p.k3);
        // For u < 0 substitute u = -t, t > 0: g - 2 k2 t + 3 k3 t^2.
        let u_min = -first_positive_root(gain_neg, -2.0 * p.k2, 3.0 * p.k3);
        let mut s = Sensor {
            p,
            gain_pos,
            gain_neg,
            u_max,
            u_min,
            v_min: f64::NEG_INFINITY,
            v_max: f64::INFINITY,
        };
        if u_max.is_finite() {
            s.v_max = s.nonlinearity(u_max);
        }
        if u_min.is_finite() {
            s.v_min = s.nonlinearity(u_min);
        }
        Ok(s)
    }

    /// The parameters.
    pub fn params(&self) -> &SensorParams {
        &self.p
    }

    /// The interval of `u` (input past the dead zone) on which the nonlinearity is
    /// one-to-one: `(u_min, u_max)`, possibly infinite.
    pub fn monotonic_range(&self) -> (f64, f64) {
        (self.u_min, self.u_max)
    }

    #[inline]
    fn nonlinearity(&self, u: f64) -> f64 {
        let g = if u >= 0.0 {
            self.gain_pos
        } else {
            self.gain_neg
        };
        u * (g + u * (self.p.k2 + u * self.p.k3))
    }

    #[inline]
    fn nonlinearity_slope(&self, u: f64) -> f64 {
        let g = if u >= 0.0 {
            self.gain_pos
        } else {
            self.gain_neg
        };
        g + u * (2.0 * self.p.k2 + 3.0 * self.p.k3 * u)
    }

    /// Steps 1-4 of the forward map (everything but quantization).
    #[inline]
    pub fn analog(&self, x: f64) -> f64 {
        let d = self.p.dead_zone;
        let u = if x.abs() <= d {
            0.0
        } else {
            x - d * x.signum()
        };
        let w = self.nonlinearity(u) + self.p.bias;
        // NaN passes through clamp unchanged.
        w.clamp(-self.p.saturation, self.p.saturation)
    }

    #[inline]
    fn round_to_step(&self, w: f64) -> f64 {
        let q = self.p.quantum;
        if q > 0.0 {
            q * (w / q).round()
        } else {
            w
        }
    }

    /// Forward map of one sample with independent quantization.
    #[inline]
    pub fn output_one(&self, x: f64) -> f64 {
        self.round_to_step(self.analog(x))
    }

    /// Solve `nonlinearity(u) = v` on the monotonic branch of sign(v), by Newton's
    /// method safeguarded with bisection. NaN where `v` is outside the image of the
    /// monotonic range.
    fn invert_nonlinearity(&self, v: f64) -> f64 {
        if v == 0.0 || v.is_nan() {
            return v;
        }
        if v > self.v_max || v < self.v_min {
            return f64::NAN;
        }
        let g = if v > 0.0 {
            self.gain_pos
        } else {
            self.gain_neg
        };
        if self.p.k2 == 0.0 && self.p.k3 == 0.0 {
            return v / g;
        }
        // Fast path: from the first-order series inverse u = w - (k2 w^2 + k3 w^3)/g
        // (w = v/g), three Newton steps without branches (so the CPU overlaps
        // successive samples) reach rounding for a mild nonlinearity. Accept the
        // result only if it is on the right branch and its residual is at
        // rounding level; otherwise take the safeguarded path below.
        let w = v / g;
        let mut u = w - w * w * (self.p.k2 + w * self.p.k3) / g;
        for _ in 0..3 {
            u -= (self.nonlinearity(u) - v) / self.nonlinearity_slope(u);
        }
        let on_branch = if v > 0.0 {
            u > 0.0 && u <= self.u_max
        } else {
            u < 0.0 && u >= self.u_min
        };
        let scale = u.abs() * (g + u.abs() * (self.p.k2.abs() + u.abs() * self.p.k3.abs()));
        if on_branch && (self.nonlinearity(u) - v).abs() <= 4.0 * f64::EPSILON * scale {
            return u;
        }
        self.invert_safeguarded(v, g)
    }

    /// Newton's method safeguarded by bisection on a bracket of the branch of
    /// sign(v): always converges on the monotonic range.
    fn invert_safeguarded(&self, v: f64, g: f64) -> f64 {
        // Bracket [lo, hi] on the branch of sign(v); an infinite end is replaced
        // by doubling until it encloses the root.
        let (mut lo, mut hi) = if v > 0.0 {
            (0.0, self.u_max)
        } else {
            (self.u_min, 0.0)
        };
        if v > 0.0 && !hi.is_finite() {
            hi = (v / g).max(f64::MIN_POSITIVE);
            while self.nonlinearity(hi) < v {
                hi *= 2.0;
            }
        } else if v < 0.0 && !lo.is_finite() {
            lo = (v / g).min(-f64::MIN_POSITIVE);
            while self.nonlinearity(lo) > v {
                lo *= 2.0;
            }
        }
        let w = v / g;
        let mut u = (w - w * w * (self.p.k2 + w * self.p.k3) / g).clamp(lo, hi);
        for _ in 0..200 {
            let r = self.nonlinearity(u) - v;
            if r == 0.0 {
                return u;
            }
            if r > 0.0 {
                hi = u;
            } else {
                lo = u;
            }
            let mut next = u - r / self.nonlinearity_slope(u);
            if !(next > lo && next < hi) {
                next = 0.5 * (lo + hi);
            }
            if (next - u).abs() <= 2.0 * f64::EPSILON * u.abs() {
                return next;
            }
            u = next;
        }
        u
    }

    /// Inverse map of one output sample: the true input that produces `y`.
    ///
    /// A quantized output is first taken to its cell centre (the nearest multiple
    /// of `q`). Inside the dead zone the answer is 0; outside the monotonic range
    /// it is NaN; at saturation it is the input that reaches the clip (a lower
    /// bound of the magnitude). See [`Sensor::ambiguous_one`].
    #[inline]
    pub fn input_one(&self, y: f64) -> f64 {
        self.input_with_bias(y, self.p.bias)
    }

    /// [`Sensor::input_one`] with `bias` in place of the model's own (the same
    /// arithmetic): a temperature model supplies its bias sample by sample.
    #[inline]
    pub fn input_with_bias(&self, y: f64, bias: f64) -> f64 {
        if !y.is_finite() {
            return f64::NAN;
        }
        let v = self.round_to_step(y) - bias;
        let u = self.invert_nonlinearity(v);
        let d = self.p.dead_zone;
        if u == 0.0 || d == 0.0 {
            u
        } else {
            u + d * u.signum()
        }
    }

    /// True where the input cannot be recovered from `y`: the output's cell meets
    /// the dead zone's output, the output sits at saturation, the output lies
    /// outside the image of the monotonic range, or `y` is not finite.
    #[inline]
    pub fn ambiguous_one(&self, y: f64) -> bool {
        if !y.is_finite() {
            return true;
        }
        let yc = self.round_to_step(y);
        let r = self.p.saturation;
        if r.is_finite() {
            let top = self.round_to_step(r);
            let bottom = self.round_to_step(-r);
            if yc >= top || yc <= bottom {
                return true;
            }
        }
        if self.p.dead_zone > 0.0 && (yc - self.p.bias).abs() <= 0.5 * self.p.quantum {
            return true;
        }
        self.invert_nonlinearity(yc - self.p.bias).is_nan()
    }

    /// Forward map of an array of true inputs, of any shape. With
    /// [`Quantizer::Accumulating`] axis 0 is time and every other index is its own
    /// channel, each carrying its quantization residual to its next sample.
    /// NaN inputs give NaN outputs (and an accumulating channel stays NaN after one).
    pub fn output(&self, x: ArrayViewD<'_, f64>, quantizer: Quantizer) -> ArrayD<f64> {
        match quantizer {
            Quantizer::Independent => x.mapv(|v| self.output_one(v)),
            Quantizer::Accumulating => {
                let mut out = x.mapv(|v| self.analog(v));
                if self.p.quantum > 0.0 && out.ndim() > 0 {
                    for mut lane in out.lanes_mut(Axis(0)) {
                        self.accumulate_lane(lane.iter_mut());
                    }
                }
                out
            }
        }
    }

    /// Quantize the running integral of one channel in place.
    fn accumulate_lane<'a>(&self, lane: impl Iterator<Item = &'a mut f64>) {
        let q = self.p.quantum;
        let mut residual = 0.0;
        for w in lane {
            let v = *w + residual;
            let y = q * (v / q).round();
            residual = v - y;
            *w = y;
        }
    }

    /// Inverse map of an array of outputs, of any shape (see [`Sensor::input_one`]).
    pub fn input(&self, y: ArrayViewD<'_, f64>) -> ArrayD<f64> {
        y.mapv(|v| self.input_one(v))
    }

    /// Mask of the outputs whose input cannot be recovered (see [`Sensor::ambiguous_one`]).
    pub fn ambiguous(&self, y: ArrayViewD<'_, f64>) -> ArrayD<bool> {
        let mut out = ArrayD::from_elem(y.raw_dim(), false);
        Zip::from(&mut out)
            .and(&y)
            .for_each(|o, &v| *o = self.ambiguous_one(v));
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array1, Array2};

    fn sensor(p: SensorParams) -> Sensor {
        Sensor::new(p).expect("valid parameters")
    }

    #[test]
    fn inverse_of_forward_is_identity_on_the_monotonic_range() {
        let s = sensor(SensorParams {
            bias: 0.3,
            scale_factor: 0.02,
            asymmetry: 0.01,
            k2: 1e-3,
            k3: -2e-5,
            dead_zone: 0.05,
            ..Default::default()
        });
        for i in -2000..=2000 {
            let x = i as f64 * 0.01;
            if x.abs() <= 0.05 {
                continue;
            }
            let back = s.input_one(s.output_one(x));
            assert!((back - x).abs() <= 1e-12 * x.abs(), "x={x} back={back}");
        }
    }

    #[test]
    fn dead_zone_maps_to_zero_and_is_ambiguous() {
        let s = sensor(SensorParams {
            bias: 1.0,
            dead_zone: 0.5,
            ..Default::default()
        });
        let y = s.output_one(0.2);
        assert_eq!(y, 1.0);
        assert_eq!(s.input_one(y), 0.0);
        assert!(s.ambiguous_one(y));
        assert!(!s.ambiguous_one(s.output_one(2.0)));
    }

    #[test]
    fn saturation_is_ambiguous() {
        let s = sensor(SensorParams {
            saturation: 10.0,
            ..Default::default()
        });
        assert_eq!(s.output_one(50.0), 10.0);
        assert!(s.ambiguous_one(10.0));
        assert!(s.ambiguous_one(-10.0));
        assert!(!s.ambiguous_one(9.0));
    }

    #[test]
    fn outside_the_monotonic_range_is_nan() {
        // v = u - 0.1 u^2 peaks at u = 5 with v = 2.5.
        let s = sensor(SensorParams {
            k2: -0.1,
            ..Default::default()
        });
        assert!((s.monotonic_range().1 - 5.0).abs() < 1e-12);
        assert!(s.input_one(3.0).is_nan());
        assert!(s.ambiguous_one(3.0));
        let x = 4.0;
        assert!((s.input_one(s.output_one(x)) - x).abs() < 1e-12 * x);
    }

    #[test]
    fn accumulating_quantizer_keeps_the_integral_within_half_a_step() {
        let q = 0.1;
        let s = sensor(SensorParams {
            quantum: q,
            ..Default::default()
        });
        let n = 100_000;
        let x = Array1::from_shape_fn(n, |k| (k as f64 * 0.013).sin() * 1.37 + 0.021);
        let y = s.output(x.view().into_dyn(), Quantizer::Accumulating);
        let (mut sx, mut sy) = (0.0, 0.0);
        for (a, b) in x.iter().zip(y.iter()) {
            sx += a;
            sy += b;
            assert!((sy - sx).abs() <= 0.5 * q + 1e-9);
        }
    }

    #[test]
    fn accumulating_channels_are_independent() {
        let s = sensor(SensorParams {
            quantum: 1.0,
            ..Default::default()
        });
        let x = Array2::from_shape_fn((1000, 2), |(k, c)| 0.3 + 0.1 * c as f64 + 1e-3 * k as f64);
        let both = s.output(x.view().into_dyn(), Quantizer::Accumulating);
        for c in 0..2 {
            let one = s.output(x.column(c).into_dyn(), Quantizer::Accumulating);
            let col: Vec<f64> = both.index_axis(Axis(1), c).iter().copied().collect();
            let alone: Vec<f64> = one.iter().copied().collect();
            assert_eq!(col, alone);
        }
    }

    #[test]
    fn nan_propagates() {
        let s = sensor(SensorParams {
            quantum: 0.5,
            ..Default::default()
        });
        assert!(s.output_one(f64::NAN).is_nan());
        assert!(s.input_one(f64::NAN).is_nan());
        assert!(s.ambiguous_one(f64::NAN));
    }

    #[test]
    fn bad_parameters_are_refused() {
        assert!(Sensor::new(SensorParams {
            dead_zone: -1.0,
            ..Default::default()
        })
        .is_err());
        assert!(Sensor::new(SensorParams {
            scale_factor: -1.5,
            ..Default::default()
        })
        .is_err());
        assert!(Sensor::new(SensorParams {
            k2: f64::NAN,
            ..Default::default()
        })
        .is_err());
    }
}

#[cfg(test)]
mod inverse_tests;
