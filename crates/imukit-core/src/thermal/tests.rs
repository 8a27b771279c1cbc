use super::*;
use approx::assert_abs_diff_eq;
use ndarray::{array, Array3};

fn range() -> Range {
    Range::new(25.0, 0.0, 50.0).unwrap()
}

#[test]
fn horner_matches_powers_and_clamps() {
    let c = array![[1.0, -2.0], [0.5, 0.0], [0.0, 1e-3], [2e-4, 0.0]];
    let temps = array![25.0, 40.0, -10.0, 60.0];
    let (v, flags) = evaluate(temps.view(), range(), c.view()).unwrap();
    for (k, &t) in temps.iter().enumerate() {
        let x: f64 = t.clamp(0.0, 50.0) - 25.0;
        assert_abs_diff_eq!(v[[k, 0]], 1.0 + 0.5 * x + 2e-4 * x.powi(3), epsilon = 1e-12);
        assert_abs_diff_eq!(v[[k, 1]], -2.0 + 1e-3 * x * x, epsilon = 1e-12);
    }
    assert_eq!(flags.to_vec(), vec![0, 0, -1, 1]);
}

fn poly_arrays() -> (Array2<f64>, Array3<f64>) {
    let bias = array![[0.1, -0.2, 0.3], [1e-3, 2e-3, -1e-3], [1e-5, 0.0, 2e-5]];
    let mut m = Array3::zeros((2, 3, 3));
    for i in 0..3 {
        m[[0, i, i]] = 1.0 + 0.01 * i as f64;
        m[[1, i, i]] = 1e-4;
    }
    m[[0, 0, 1]] = 2e-3;
    m[[1, 2, 0]] = -3e-5;
    (bias, m)
}

#[test]
fn compensate_inverts_forward() {
    let (bias, m) = poly_arrays();
    let p = Polynomials {
        bias: bias.view(),
        matrix: m.view(),
    };
    let z_in = array![[1.0, 2.0, -3.0], [0.0, 9.8, 0.1], [-4.0, 0.5, 2.0]];
    let temps = array![10.0, 30.0, 70.0];
    let (z_out, f1) = forward(z_in.view(), temps.view(), range(), p).unwrap();
    let (back, f2) = compensate(z_out.view(), temps.view(), range(), p).unwrap();
    assert_eq!(f1, f2);
    for (a, b) in back.iter().zip(z_in.iter()) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-12);
    }
}

#[test]
fn redundant_cluster_inverts_forward() {
    let mut m = Array3::zeros((2, 4, 3));
    let axes = [
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [0.0, 0.0, 1.0],
        [0.6, 0.0, 0.8],
    ];
    for (i, a) in axes.iter().enumerate() {
        for j in 0..3 {
            m[[0, i, j]] = a[j];
            m[[1, i, j]] = 1e-4 * a[j];
        }
    }
    let bias = array![[0.1, 0.2, 0.3, 0.4], [1e-3, 0.0, 0.0, -1e-3]];
    let p = Polynomials {
        bias: bias.view(),
        matrix: m.view(),
    };
    let z_in = array![[1.0, 2.0, -3.0]];
    let temps = array![42.0];
    let (z_out, _) = forward(z_in.view(), temps.view(), range(), p).unwrap();
    let (back, _) = compensate(z_out.view(), temps.view(), range(), p).unwrap();
    for (a, b) in back.iter().zip(z_in.iter()) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-12);
    }
}

#[test]
fn lag_follows_a_ramp_with_delay_tau() {
    let t = Array1::linspace(0.0, 1000.0, 2001);
    let temps = t.mapv(|s| 0.1 * s);
    let die = lag_filter(t.view(), temps.view(), 20.0, None).unwrap();
    // After many tau the die lags a ramp of slope r by r * tau.
    assert_abs_diff_eq!(temps[2000] - die[2000], 0.1 * 20.0, epsilon = 1e-9);
    // Chunked with the state carried equals one pass.
    let first = lag_filter(
        t.slice(ndarray::s![..1001]),
        temps.slice(ndarray::s![..1001]),
        20.0,
        None,
    )
    .unwrap();
    let rest = lag_filter(
        t.slice(ndarray::s![1000..]),
        temps.slice(ndarray::s![1000..]),
        20.0,
        Some(first[1000]),
    )
    .unwrap();
    assert_abs_diff_eq!(rest[1000], die[2000], epsilon = 1e-12);
    // Exact for a ramp: independent of the sample spacing.
    let t2 = array![0.0, 1000.0];
    let d2 = lag_filter(t2.view(), array![0.0, 100.0].view(), 20.0, None).unwrap();
    assert_abs_diff_eq!(d2[1], die[2000], epsilon = 1e-9);
}

#[test]
fn refusals_say_what_is_wrong() {
    assert!(Range::new(0.0, 5.0, 1.0).is_err());
    let c = array![[1.0]];
    let err = evaluate(array![f64::NAN].view(), range(), c.view()).unwrap_err();
    assert!(err.to_string().contains("sample 0"));
    let t = array![0.0, 1.0];
    assert!(lag_filter(t.view(), array![1.0].view(), 1.0, None).is_err());
    assert!(lag_filter(t.view(), array![1.0, 2.0].view(), -1.0, None).is_err());
}

#[test]
fn moments_sum_by_group() {
    let x = array![0.5, -1.0, 2.0];
    let z = array![[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]];
    let g = array![0_i64, 1, 0];
    let m = moments(x.view(), z.view(), g.view(), 2, 1).unwrap();
    assert_abs_diff_eq!(m.power[[0, 0]], 2.0);
    assert_abs_diff_eq!(m.power[[0, 2]], 0.25 + 4.0);
    assert_abs_diff_eq!(m.cross[[0, 1, 1]], 0.5 * 2.0 + 2.0 * 6.0);
    assert_abs_diff_eq!(m.square[[1, 0]], 9.0);
    assert!(moments(x.view(), z.view(), array![0_i64, 2, 0].view(), 2, 1).is_err());
}

/// The lag inside the pass equals the lag filter followed by the compensation,
/// the reading offset equals shifting the temperatures, and a stream cut in
/// two chunks (the state carried) equals one pass.
#[test]
fn chain_lag_offset_and_chunks_match_the_separate_steps() {
    let (bias, m) = poly_arrays();
    let p = Polynomials {
        bias: bias.view(),
        matrix: m.view(),
    };
    let k = 40;
    let t = Array1::from_shape_fn(k, |s| 0.5 * s as f64 + if s > 20 { 3.0 } else { 0.0 });
    let temp_c = Array1::from_shape_fn(k, |s| 5.0 + 1.5 * s as f64 - 0.01 * (s * s) as f64);
    let kelvin = temp_c.mapv(|v| v + 273.15);
    let z = Array2::from_shape_fn((k, 3), |(s, i)| (s as f64 * 0.3 + i as f64).sin() * 9.8);
    let tau = 4.0;
    let die = lag_filter(t.view(), temp_c.view(), tau, None).unwrap();
    let (want, want_flags) = compensate(z.view(), die.view(), range(), p).unwrap();
    let chain = |state| Chain {
        range: range(),
        poly: p,
        sensors: None,
        offset: -273.15,
        lag: Some(Lag { tau, state }),
    };
    let one = compensate_chain(z.view(), kelvin.view(), Some(t.view()), &chain(None)).unwrap();
    for (a, b) in one.values.iter().zip(want.iter()) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-12);
    }
    assert_eq!(one.flags, want_flags);
    let cut = 17;
    let first = compensate_chain(
        z.slice(ndarray::s![..cut, ..]),
        kelvin.slice(ndarray::s![..cut]),
        Some(t.slice(ndarray::s![..cut])),
        &chain(None),
    )
    .unwrap();
    let second = compensate_chain(
        z.slice(ndarray::s![cut.., ..]),
        kelvin.slice(ndarray::s![cut..]),
        Some(t.slice(ndarray::s![cut..])),
        &chain(first.lag),
    )
    .unwrap();
    let joined: Vec<f64> = first
        .values
        .iter()
        .chain(second.values.iter())
        .copied()
        .collect();
    // The second chunk's runs start at the cut, not where the one pass's do:
    // the die temperatures agree within the roundings of the recurrence
    // (`block_tests::scan_tolerance`: |y|, |c| <= 2 * 50), and z_in moves
    // with T by at most |b_1| + 2 |b_2| |dT| + |M_1| |z| / 0.99 < 1e-2 per
    // degree for these polynomials.
    let times = t.as_slice().unwrap();
    let tol = super::block_tests::scan_tolerance(100.0, super::block_tests::decay_sum(times, tau));
    for (s, (a, b)) in joined.iter().zip(one.values.iter()).enumerate() {
        assert!((a - b).abs() <= 1e-2 * tol, "value {s}: {a} against {b}");
    }
    let (a, b) = (second.lag.unwrap(), one.lag.unwrap());
    assert_eq!((a.t, a.temperature), (b.t, b.temperature));
    assert!((a.die - b.die).abs() <= tol);
    // Time running backwards is refused.
    let mut back = t.clone();
    back[5] = back[4] - 1.0;
    assert!(compensate_chain(z.view(), kelvin.view(), Some(back.view()), &chain(None)).is_err());
}

/// With sensor models, each sensor's inverse takes the bias b_i(T) joined to
/// its own: with the temperature terms zero that is the constant chain
/// (sensor inverse with bias + b_0, then M_0^-1).
#[test]
fn chain_with_sensor_models_is_the_constant_chain_at_zero_temperature_terms() {
    use crate::models::sensor::{Sensor, SensorParams};
    let (mut bias, mut m) = poly_arrays();
    bias.slice_mut(ndarray::s![1.., ..]).fill(0.0);
    m.slice_mut(ndarray::s![1.., .., ..]).fill(0.0);
    let p = Polynomials {
        bias: bias.view(),
        matrix: m.view(),
    };
    let sensors: Vec<Sensor> = (0..3)
        .map(|i| {
            Sensor::new(SensorParams {
                bias: 0.01 * i as f64,
                asymmetry: 2e-3,
                k2: 1e-4 * (i as f64 - 1.0),
                k3: -2e-6,
                dead_zone: if i == 1 { 1e-3 } else { 0.0 },
                ..SensorParams::default()
            })
            .unwrap()
        })
        .collect();
    let z = Array2::from_shape_fn((30, 3), |(s, i)| ((s * 7 + i) as f64 * 0.37).sin() * 9.0);
    let temps = Array1::from_shape_fn(30, |s| -20.0 + 3.0 * s as f64);
    let chain = Chain {
        range: range(),
        poly: p,
        sensors: Some(&sensors),
        offset: 0.0,
        lag: None,
    };
    let got = compensate_chain(z.view(), temps.view(), None, &chain).unwrap();
    let m0 = nalgebra::Matrix3::from_fn(|i, j| m[[0, i, j]]);
    let inv = m0.try_inverse().unwrap();
    for s in 0..30 {
        let u = nalgebra::Vector3::from_fn(|i, _| {
            let applied = Sensor::new(SensorParams {
                bias: sensors[i].params().bias + bias[[0, i]],
                ..*sensors[i].params()
            })
            .unwrap();
            applied.input_one(z[[s, i]])
        });
        let want = inv * u;
        for i in 0..3 {
            assert_abs_diff_eq!(got.values[[s, i]], want[i], epsilon = 1e-12 * 10.0);
        }
    }
}

/// Blocks of repeated readings (a thermometer slower than the IMU) reuse the
/// evaluated model; a block, a tail and a change mid-block all invert forward.
#[test]
fn repeated_and_changing_temperatures_invert_forward() {
    let (bias, m) = poly_arrays();
    let p = Polynomials {
        bias: bias.view(),
        matrix: m.view(),
    };
    let k = 101;
    let temps = Array1::from_shape_fn(k, |s| -5.0 + 7.0 * (s / 13) as f64);
    let z_in = Array2::from_shape_fn((k, 3), |(s, i)| ((s * 3 + i) as f64 * 0.71).cos() * 9.8);
    let (z_out, f1) = forward(z_in.view(), temps.view(), range(), p).unwrap();
    let (back, f2) = compensate(z_out.view(), temps.view(), range(), p).unwrap();
    assert_eq!(f1, f2);
    for (a, b) in back.iter().zip(z_in.iter()) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-12);
    }
}

/// A constant M (q = 0) takes the path that evaluates only b(T).
#[test]
fn constant_matrix_inverts_forward() {
    let (bias, m) = poly_arrays();
    let m0 = m.slice(ndarray::s![..1, .., ..]).to_owned();
    let p = Polynomials {
        bias: bias.view(),
        matrix: m0.view(),
    };
    let k = 37;
    let temps = Array1::from_shape_fn(k, |s| -10.0 + 2.0 * s as f64);
    let z_in = Array2::from_shape_fn((k, 3), |(s, i)| ((s * 5 + i) as f64 * 0.31).sin() * 9.8);
    let (z_out, _) = forward(z_in.view(), temps.view(), range(), p).unwrap();
    let (back, _) = compensate(z_out.view(), temps.view(), range(), p).unwrap();
    for (a, b) in back.iter().zip(z_in.iter()) {
        assert_abs_diff_eq!(a, b, epsilon = 1e-12);
    }
}
