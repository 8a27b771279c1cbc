//! The N = 3 pass ([`super::block`], reached through [`compensate_chain`])
//! against a straightforward per-sample evaluation written apart: the reading
//! offset, the lag by [`lag_filter`], the clamp, b(T) and M(T) as sums of
//! powers, the sensors' inverses with the bias b_i(T) joined to theirs, and
//! M(T)^-1 by LU. Every variant of the pass (constant M without and with
//! sensor models, a temperature-dependent M without and with them, the
//! unrolled and the looped Horner) over lengths that are not multiples of
//! the block or of the vector width, with and without a lag.

use super::reader::Reader;
use super::*;
use crate::models::sensor::{Sensor, SensorParams};
use ndarray::array;
use ndarray::Array3;

const OFFSET: f64 = -273.15;
const TAU: f64 = 3.0;

fn range() -> Range {
    Range::new(25.0, 0.0, 50.0).unwrap()
}

/// b (p + 1, 3) and M (q + 1, 3, 3): M_0 near the identity, small terms.
fn model(p: usize, q: usize) -> (Array2<f64>, Array3<f64>) {
    let bias = Array2::from_shape_fn((p + 1, 3), |(k, i)| {
        0.1 * (i as f64 - 1.0)
            + if k > 0 {
                1e-2 * (-0.05f64).powi(k as i32)
            } else {
                0.0
            }
    });
    let m = Array3::from_shape_fn((q + 1, 3, 3), |(k, i, j)| {
        let base = if i == j {
            1.0 + 0.01 * i as f64
        } else {
            2e-3 * (i as f64 - j as f64)
        };
        if k == 0 {
            base
        } else {
            1e-4 * (0.1f64).powi(k as i32 - 1) * ((3 * i + j + k) as f64 * 0.7).sin()
        }
    });
    (bias, m)
}

fn sensors() -> Vec<Sensor> {
    (0..3)
        .map(|i| {
            Sensor::new(SensorParams {
                bias: 0.01 * i as f64,
                scale_factor: 1e-3,
                asymmetry: 2e-3,
                k2: 1e-4 * (i as f64 - 1.0),
                k3: 2e-6, // with k2^2 < 3 k3: monotonic everywhere
                dead_zone: if i == 1 { 1e-3 } else { 0.0 },
                ..SensorParams::default()
            })
            .unwrap()
        })
        .collect()
}

/// Readings (K) that cross both ends of the range, in K, with times (s):
/// half a second apart (a gap of 3 s mid-way), so that the lag's ramp terms
/// `slope * tau` stay within a few times the temperature (they cancel in the
/// die temperature, which amplifies the rounding of `exp(-h / tau)` by them).
fn samples(k: usize) -> (Array1<f64>, Array1<f64>, Array2<f64>) {
    let t = Array1::from_shape_fn(k, |s| 0.5 * s as f64 + if s > k / 2 { 3.0 } else { 0.0 });
    let kelvin = Array1::from_shape_fn(k, |s| 273.15 + 25.0 + 40.0 * ((s as f64) * 0.173).sin());
    let z = Array2::from_shape_fn((k, 3), |(s, i)| ((s * 7 + 3 * i) as f64 * 0.37).sin() * 9.0);
    (t, kelvin, z)
}

/// `sum_k c[k] x^k` by powers.
fn powers(c: impl Iterator<Item = f64>, x: f64) -> f64 {
    c.enumerate().map(|(k, ck)| ck * x.powi(k as i32)).sum()
}

/// The per-sample reference: z_in (K, 3) and flags.
fn reference(
    bias: &Array2<f64>,
    m: &Array3<f64>,
    sensors: Option<&[Sensor]>,
    lag: bool,
    (t, kelvin, z): (&Array1<f64>, &Array1<f64>, &Array2<f64>),
) -> (Array2<f64>, Vec<i8>) {
    let reading = kelvin.mapv(|v| v + OFFSET);
    let die = if lag {
        lag_filter(t.view(), reading.view(), TAU, None).unwrap()
    } else {
        reading
    };
    let r = range();
    let mut out = Array2::zeros(z.dim());
    let mut flags = Vec::new();
    for (s, &temp) in die.iter().enumerate() {
        flags.push(if temp < r.low {
            -1
        } else {
            i8::from(temp > r.high)
        });
        let x = temp.clamp(r.low, r.high) - r.reference;
        let b: Vec<f64> = (0..3)
            .map(|i| powers(bias.column(i).iter().copied(), x))
            .collect();
        let mt = nalgebra::Matrix3::from_fn(|i, j| {
            powers(m.slice(ndarray::s![.., i, j]).iter().copied(), x)
        });
        let u = nalgebra::Vector3::from_fn(|i, _| match sensors {
            None => z[[s, i]] - b[i],
            Some(sn) => Sensor::new(SensorParams {
                bias: sn[i].params().bias + b[i],
                ..*sn[i].params()
            })
            .unwrap()
            .input_one(z[[s, i]]),
        });
        let v = mt.lu().solve(&u).expect("M(T) regular in these tests");
        for i in 0..3 {
            out[[s, i]] = v[i];
        }
    }
    (out, flags)
}

fn run(
    bias: &Array2<f64>,
    m: &Array3<f64>,
    sensors: Option<&[Sensor]>,
    lag: bool,
    (t, kelvin, z): (&Array1<f64>, &Array1<f64>, &Array2<f64>),
) -> Result<Compensation, CoreError> {
    let chain = Chain {
        range: range(),
        poly: Polynomials {
            bias: bias.view(),
            matrix: m.view(),
        },
        sensors,
        offset: OFFSET,
        lag: lag.then_some(Lag {
            tau: TAU,
            state: None,
        }),
    };
    compensate_chain(z.view(), kelvin.view(), Some(t.view()), &chain)
}

/// (p, q): constant M with a cubic bias (the affine pass), a bias without
/// temperature terms, M linear and quadratic (unrolled Horner), M cubic and
/// a bias of degree 9 (10 coefficients: the looped Horner).
const ORDERS: [(usize, usize); 6] = [(3, 0), (0, 0), (9, 0), (3, 1), (2, 2), (3, 3)];

#[test]
fn every_variant_matches_the_per_sample_evaluation() {
    let sn = sensors();
    for k in [1, 3, 5, 127, 128, 129, 261] {
        let data = samples(k);
        let data = (&data.0, &data.1, &data.2);
        for (p, q) in ORDERS {
            let (bias, m) = model(p, q);
            for with_sensors in [false, true] {
                let sensors = with_sensors.then_some(&sn[..]);
                for lag in [false, true] {
                    let got = run(&bias, &m, sensors, lag, data).unwrap();
                    let (want, flags) = reference(&bias, &m, sensors, lag, data);
                    let what = format!("K {k}, p {p}, q {q}, sensors {with_sensors}, lag {lag}");
                    assert_eq!(got.flags.to_vec(), flags, "{what}");
                    let count = |v: i8| flags.iter().filter(|&&f| f == v).count();
                    assert_eq!((got.below, got.above), (count(-1), count(1)), "{what}");
                    for ((s, i), w) in want.indexed_iter() {
                        // The adjugate over the determinant and LU of an M(T)
                        // within 2 % of the identity agree to a few ulps of
                        // the result's magnitude (|z| <= 9.3).
                        let g = got.values[[s, i]];
                        assert!(
                            (g - w).abs() <= 1e-13 * (1.0 + w.abs()),
                            "{what}: sample {s} axis {i}: {g} against {w}"
                        );
                    }
                }
            }
        }
    }
}

/// The first sample whose M(T) is singular is named, wherever it falls in a
/// block; a singular constant M is refused at sample 0.
#[test]
fn a_singular_m_names_its_sample() {
    let sn = sensors();
    // M(T) = I + M_1 x with M_1[0][0] = -1 / x_s: singular where x = x_s.
    let x_s = 10.0;
    let mut m = Array3::zeros((2, 3, 3));
    for i in 0..3 {
        m[[0, i, i]] = 1.0;
    }
    m[[1, 0, 0]] = -1.0 / x_s;
    let bias = Array2::from_shape_fn((4, 3), |(k, i)| 1e-3 * (k + i) as f64);
    for (k, at) in [(300, 0), (300, 131), (300, 299), (7, 5), (130, 129)] {
        let (t, _, z) = samples(k);
        // Every other sample at T_0 - 5, the singular one at T_0 + x_s (K).
        let kelvin = Array1::from_shape_fn(k, |s| 273.15 + 25.0 + if s == at { x_s } else { -5.0 });
        for with_sensors in [false, true] {
            let sensors = with_sensors.then_some(&sn[..]);
            let err = run(&bias, &m, sensors, false, (&t, &kelvin, &z)).unwrap_err();
            assert!(
                err.to_string()
                    .contains(&format!("singular at sample {at}:")),
                "K {k}, at {at}, sensors {with_sensors}: {err}"
            );
        }
    }
    let m0 = Array3::from_shape_fn(
        (1, 3, 3),
        |(_, i, j)| if i == j && i != 2 { 1.0 } else { 0.0 },
    );
    let (t, kelvin, z) = samples(9);
    for sensors in [None, Some(&sn[..])] {
        let err = run(&bias, &m0, sensors, false, (&t, &kelvin, &z)).unwrap_err();
        assert!(err.to_string().contains("singular at sample 0:"), "{err}");
    }
}

/// A non-finite reading, or (with a lag) time running backwards, is refused
/// naming its sample, in the last short block as in a full one.
#[test]
fn a_non_finite_reading_names_its_sample() {
    let (bias, m) = model(3, 1);
    for (k, at) in [(300, 200), (300, 5), (131, 130)] {
        let (t, mut kelvin, z) = samples(k);
        kelvin[at] = f64::NAN;
        for lag in [false, true] {
            let err = run(&bias, &m, None, lag, (&t, &kelvin, &z)).unwrap_err();
            assert!(
                err.to_string().contains(&format!("sample {at} is NaN")),
                "{err}"
            );
        }
        let (mut t, kelvin, z) = samples(k);
        t[at] = t[at - 1] - 0.25;
        let err = run(&bias, &m, None, true, (&t, &kelvin, &z)).unwrap_err();
        assert!(
            err.to_string()
                .contains(&format!("sample {at} is -0.25 s after")),
            "{err}"
        );
    }
}

/// How far two evaluations of the lag's recurrence `y_k = d_k y_(k-1) + c_k`
/// (the same `d`, `c`) in different orders can be apart, for `|y|, |c| <=
/// y_max`. A rounding (relative `eps / 2`, of a value of at most `2 y_max`:
/// at most `eps y_max`) made at sample j reaches sample k multiplied by
/// `d_(j+1) ... d_k`, so the roundings add up to at most `eps y_max sum`
/// per rounding a step, `sum` the largest `sum_(j <= k) d_(j+1) ... d_k`
/// ([`decay_sum`]; `1 / (1 - d)` for a constant `d < 1`). Sample by sample:
/// two a step. The scan (`reader::scan`): its three doublings round
/// `C_k` (each a difference of die temperatures, within `2 y_max`) twice
/// and `D_k <= 1` once each (`2.5` a doubling, `7.5` in all), and its last
/// recurrence, over every eighth step of the chain, twice more: `9.5`. Apart
/// by at most `11.5 eps y_max sum`.
pub(super) fn scan_tolerance(y_max: f64, sum: f64) -> f64 {
    12.0 * f64::EPSILON * y_max * (sum + 1.0)
}

/// The largest `sum_(j <= k) d_(j+1) ... d_k` of the decays
/// `d = exp(-h / tau)` of the steps of `t` (the recurrence `S_k = d_k S_(k-1) + 1`).
pub(super) fn decay_sum(t: &[f64], tau: f64) -> f64 {
    let mut sum = 1.0f64;
    let mut most = 1.0f64;
    for w in t.windows(2) {
        sum = (-(w[1] - w[0]) / tau).exp() * sum + 1.0;
        most = most.max(sum);
    }
    most
}

/// The lagged reading, the temperatures read a block at a time from the
/// start of a stream (as the passes read them), gives the bits of
/// [`lag_filter`] (the same runs), over steps that vary (the decay's `exp`
/// taken again), repeat exactly and are zero (no slope); read in blocks of
/// uneven lengths or from a carried state it agrees with it within
/// [`scan_tolerance`] (its runs start elsewhere), and so does the state it
/// leaves.
#[test]
fn the_lagged_block_reading_is_the_lag_filter() {
    let k = 1000;
    let mut t = Array1::zeros(k);
    for s in 1..k {
        let h = match s % 7 {
            0 => 0.0,
            1 | 2 => 0.005,
            _ => 0.005 * (1.0 + 1e-9 * s as f64) + if s % 97 == 0 { 2.0 } else { 0.0 },
        };
        t[s] = t[s - 1] + h;
    }
    let kelvin = Array1::from_shape_fn(k, |s| 273.15 + 25.0 + 40.0 * ((s as f64) * 0.0173).sin());
    let (times, temps) = (t.as_slice().unwrap(), kelvin.as_slice().unwrap());
    let celsius = kelvin.mapv(|v| v + OFFSET);
    let r = range();
    let clamp = |v: f64| v.clamp(r.low, r.high) - r.reference;
    let read = |state: Option<LagState>, lengths: &[usize]| {
        let mut reader = Reader::new(temps, times, OFFSET, r, Some(Lag { tau: TAU, state }));
        let (mut xs, mut flags) = (vec![0.0f64; k], vec![0i8; k]);
        let mut s0 = 0;
        for &len in lengths.iter().cycle() {
            if s0 == k {
                break;
            }
            let end = (s0 + len).min(k);
            reader
                .block(s0, &mut xs[s0..end], &mut flags[s0..end])
                .unwrap();
            s0 = end;
        }
        (xs, reader.last_lag().unwrap())
    };
    let die = lag_filter(t.view(), celsius.view(), TAU, None).unwrap();
    let want: Vec<u64> = die.iter().map(|&v| clamp(v).to_bits()).collect();
    let (blocks, last) = read(None, &[super::block::BLOCK]);
    let got: Vec<u64> = blocks.iter().map(|x| x.to_bits()).collect();
    assert_eq!(got, want);
    assert_eq!(last.die, die[k - 1]);
    // |y| <= 70 and |c| = |y_k - d_k y_(k-1)| <= 2 |y|.
    let tol = scan_tolerance(140.0, decay_sum(times, TAU));
    let (uneven, last) = read(None, &[1, 130, 128, 5, 300, 436]);
    for (s, (&g, &w)) in uneven.iter().zip(&die).enumerate() {
        assert!(
            (g - clamp(w)).abs() <= tol,
            "sample {s}: {g} against {}",
            clamp(w)
        );
    }
    assert!((last.die - die[k - 1]).abs() <= tol);
    // From a carried state: the filter with that sample in front.
    let carried = LagState {
        t: -0.01,
        temperature: 31.0,
        die: 28.5,
    };
    let t1 = ndarray::concatenate![ndarray::Axis(0), array![carried.t], t];
    let c1 = ndarray::concatenate![ndarray::Axis(0), array![carried.temperature], celsius];
    let die = lag_filter(t1.view(), c1.view(), TAU, Some(carried.die)).unwrap();
    let tol = scan_tolerance(140.0, decay_sum(t1.as_slice().unwrap(), TAU));
    let (xs, last) = read(Some(carried), &[super::block::BLOCK]);
    for (s, (&g, &w)) in xs.iter().zip(&die.as_slice().unwrap()[1..]).enumerate() {
        assert!(
            (g - clamp(w)).abs() <= tol,
            "sample {s}: {g} against {}",
            clamp(w)
        );
    }
    assert!((last.die - die[k]).abs() <= tol);
    assert_eq!((last.t, last.temperature), (t[k - 1], celsius[k - 1]));
}
