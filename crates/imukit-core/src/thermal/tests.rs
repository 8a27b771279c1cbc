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
