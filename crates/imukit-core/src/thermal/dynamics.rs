//! The thermal states a temperature model reads besides the thermometer: the
//! sequential filters of the model family (`docs/model.md`, "Temperature").
//!
//! ```text
//! die     D: dD/dt = (T - D) / tau_die        (the die lags the thermometer; D = T without)
//! slow    S: dS/dt = (T - S) / tau_slow       (package and board, minutes to tens of minutes)
//! smooth  L: dL/dt = (T - L) / tau_rate       (for the rate)
//! gradient g = D - S                          (0 without a slow state)
//! rate     r = (T - L) / tau_rate             (dT/dt smoothed over tau_rate; exact on a ramp)
//! branch   h = +1 once r > threshold, -1 once r < -threshold, held in between (0 at start)
//! ```
//!
//! Each filter is the exact response to a thermometer reading linear between
//! samples (the lag of [`super::lag_filter`]), so the states depend on the
//! time stamps, not on the sample spacing, and a stream cut into chunks gives
//! the same states to the last bit when each chunk starts from the previous
//! chunk's [`DynamicsState`].

use ndarray::{Array2, ArrayView1};

use super::reader::ramp;
use super::LagState;
use crate::CoreError;

/// Number of states per sample in the output of [`dynamic_states`]:
/// die, gradient, rate, branch.
pub const STATES: usize = 4;

/// Time constants (s; 0 switches a filter off) and the branch threshold
/// (temperature unit per s, >= 0).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dynamics {
    /// Die lag; 0: the die is at the thermometer's temperature.
    pub tau_die: f64,
    /// Slow (package, board) state; 0: no gradient.
    pub tau_slow: f64,
    /// Smoothing of the rate; 0: no rate (and no branch).
    pub tau_rate: f64,
    /// The rate beyond which the branch switches.
    pub threshold: f64,
}

impl Dynamics {
    /// Check every time constant is finite and >= 0, the threshold too.
    pub fn new(
        tau_die: f64,
        tau_slow: f64,
        tau_rate: f64,
        threshold: f64,
    ) -> Result<Self, CoreError> {
        for (name, v) in [
            ("tau_die", tau_die),
            ("tau_slow", tau_slow),
            ("tau_rate", tau_rate),
            ("threshold", threshold),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(CoreError::Parameter(format!(
                    "{name} must be finite and >= 0; got {v}"
                )));
            }
        }
        Ok(Self {
            tau_die,
            tau_slow,
            tau_rate,
            threshold,
        })
    }
}

/// The last sample of a stream: what the next chunk continues from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DynamicsState {
    /// Time stamp, s.
    pub t: f64,
    /// Thermometer reading (model unit, offset added).
    pub temperature: f64,
    /// Die temperature.
    pub die: f64,
    /// Slow state.
    pub slow: f64,
    /// The smoothed reading the rate is taken from.
    pub smooth: f64,
    /// Branch: -1, 0 or +1.
    pub branch: f64,
}

#[inline]
fn follow(temp: f64, h: f64, tau: f64, prev_t: f64, prev_temp: f64, prev: f64) -> f64 {
    if tau == 0.0 {
        return temp;
    }
    let state = LagState {
        t: prev_t,
        temperature: prev_temp,
        die: prev,
    };
    ramp(temp, h, tau, (-h / tau).exp(), state)
}

/// The states (K, [`STATES`]) of the readings `temperature` (K,) + `offset`
/// taken at `t` (K,) s, continued from `state` (None: every filter starts at
/// the first reading, the branch at 0). Returns the states and the state to
/// continue with (None for an empty chunk without a state).
pub fn dynamic_states(
    t: ArrayView1<'_, f64>,
    temperature: ArrayView1<'_, f64>,
    offset: f64,
    dynamics: Dynamics,
    state: Option<DynamicsState>,
) -> Result<(Array2<f64>, Option<DynamicsState>), CoreError> {
    let k = temperature.len();
    if t.len() != k {
        return Err(CoreError::Shape(format!(
            "t and temperature must have the same length; got {} and {k}",
            t.len()
        )));
    }
    let d = dynamics;
    let mut out = Array2::zeros((k, STATES));
    let mut prev = state;
    for s in 0..k {
        let temp = temperature[s] + offset;
        if !temp.is_finite() {
            return Err(CoreError::Parameter(format!(
                "temperature must be finite; sample {s} is {}",
                temperature[s]
            )));
        }
        let ts = t[s];
        let next = match prev {
            None => DynamicsState {
                t: ts,
                temperature: temp,
                die: temp,
                slow: temp,
                smooth: temp,
                branch: 0.0,
            },
            Some(p) => {
                let h = ts - p.t;
                if !(h.is_finite() && h >= 0.0) {
                    return Err(CoreError::Parameter(format!(
                        "time must be finite and non-decreasing; sample {s} is {h} s after \
                         the previous one"
                    )));
                }
                let die = follow(temp, h, d.tau_die, p.t, p.temperature, p.die);
                let slow = follow(temp, h, d.tau_slow, p.t, p.temperature, p.slow);
                let smooth = follow(temp, h, d.tau_rate, p.t, p.temperature, p.smooth);
                let rate = if d.tau_rate > 0.0 {
                    (temp - smooth) / d.tau_rate
                } else {
                    0.0
                };
                let branch = if rate > d.threshold {
                    1.0
                } else if rate < -d.threshold {
                    -1.0
                } else {
                    p.branch
                };
                DynamicsState {
                    t: ts,
                    temperature: temp,
                    die,
                    slow,
                    smooth,
                    branch,
                }
            }
        };
        out[[s, 0]] = next.die;
        out[[s, 1]] = if d.tau_slow > 0.0 {
            next.die - next.slow
        } else {
            0.0
        };
        out[[s, 2]] = if d.tau_rate > 0.0 {
            (next.temperature - next.smooth) / d.tau_rate
        } else {
            0.0
        };
        out[[s, 3]] = next.branch;
        prev = Some(next);
    }
    Ok((out, prev))
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{s, Array1};

    fn ramp_run(k: usize) -> (Array1<f64>, Array1<f64>) {
        let t = Array1::from_iter((0..k).map(|i| i as f64 * 0.5));
        let temp = t.mapv(|x| 20.0 + 40.0 * (x / 200.0).sin());
        (t, temp)
    }

    #[test]
    fn chunks_give_the_states_of_one_pass() {
        let (t, temp) = ramp_run(1000);
        let d = Dynamics::new(30.0, 600.0, 20.0, 0.01).unwrap();
        let (all, _) = dynamic_states(t.view(), temp.view(), 0.0, d, None).unwrap();
        let (a, st) =
            dynamic_states(t.slice(s![..377]), temp.slice(s![..377]), 0.0, d, None).unwrap();
        let (b, _) = dynamic_states(t.slice(s![377..]), temp.slice(s![377..]), 0.0, d, st).unwrap();
        assert_eq!(all.slice(s![..377, ..]), a);
        assert_eq!(all.slice(s![377.., ..]), b);
    }

    #[test]
    fn the_die_is_the_lag_filter_and_the_rate_is_exact_on_a_ramp() {
        let t = Array1::from_iter((0..4000).map(|i| i as f64));
        let temp = t.mapv(|x| 0.05 * x);
        let d = Dynamics::new(40.0, 300.0, 25.0, 0.01).unwrap();
        let (out, _) = dynamic_states(t.view(), temp.view(), 0.0, d, None).unwrap();
        let lag = super::super::lag_filter(t.view(), temp.view(), 40.0, None).unwrap();
        // The die filter here runs sample by sample, the lag filter by its
        // scan: the same recurrence to its roundings (|y|, |c| <= 2 * 200).
        let times = t.as_slice().unwrap();
        let tol = super::super::block_tests::scan_tolerance(
            400.0,
            super::super::block_tests::decay_sum(times, 40.0),
        );
        for k in 0..4000 {
            assert!((out[[k, 0]] - lag[k]).abs() <= tol, "sample {k}");
        }
        // After the transients: rate = slope, gradient = D - S = slope (tau_slow - tau_die).
        let last = out.row(3999);
        assert!((last[2] - 0.05).abs() < 1e-12);
        // the slow transient left: 0.05 * 300 * exp(-4000 / 300) = 2.4e-5
        assert!((last[1] - 0.05 * (300.0 - 40.0)).abs() < 3e-5);
        assert_eq!(last[3], 1.0);
    }

    #[test]
    fn the_branch_holds_between_the_thresholds() {
        let t = Array1::from_iter((0..3000).map(|i| i as f64));
        // up, hold, down
        let temp = t.mapv(|x| {
            if x < 1000.0 {
                0.02 * x
            } else if x < 2000.0 {
                20.0
            } else {
                20.0 - 0.02 * (x - 2000.0)
            }
        });
        let d = Dynamics::new(0.0, 0.0, 10.0, 0.005).unwrap();
        let (out, _) = dynamic_states(t.view(), temp.view(), 0.0, d, None).unwrap();
        assert_eq!(out[[900, 3]], 1.0);
        assert_eq!(out[[1900, 3]], 1.0); // held through the soak
        assert_eq!(out[[2900, 3]], -1.0);
        assert_eq!(out[[1900, 1]], 0.0); // no slow state: no gradient
    }

    #[test]
    fn bad_input_is_refused() {
        assert!(Dynamics::new(-1.0, 0.0, 0.0, 0.0).is_err());
        let t = ndarray::arr1(&[0.0, 1.0, 0.5]);
        let temp = ndarray::arr1(&[1.0, 2.0, 3.0]);
        let d = Dynamics::new(1.0, 0.0, 0.0, 0.0).unwrap();
        assert!(dynamic_states(t.view(), temp.view(), 0.0, d, None).is_err());
        let temp = ndarray::arr1(&[1.0, f64::NAN, 3.0]);
        assert!(dynamic_states(
            ndarray::arr1(&[0.0, 1.0, 2.0]).view(),
            temp.view(),
            0.0,
            d,
            None
        )
        .is_err());
    }
}
