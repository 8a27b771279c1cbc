//! The moving-window statistics against a direct two-pass computation, and the
//! reported rest levels against the noise that was put in.

use ndarray::{Array1, Array2};

use super::tests::{noise, session};
use super::*;

#[test]
fn windowed_variance_and_mean_match_a_two_pass_computation() {
    // Raw counts around 1e4 with a slow drift: the prefix sums are centred on
    // the first row, so the windowed variance keeps its digits. Prefix sums of
    // squared deviations reach ~n * 30 = 3e4, so their differences carry
    // ~eps * 3e4 = 7e-12 of absolute error against a variance of ~3.
    let n = 1000;
    let mut st = 3u64;
    let x = Array2::from_shape_fn((n, 3), |(i, c)| {
        1.0e4 * (1.0 + c as f64) + 0.002 * i as f64 + noise(&mut st)
    });
    for h in [1, 7, 25] {
        let (var, mean) = windowed(&x.view(), h);
        for i in 0..n {
            let lo = i.saturating_sub(h);
            let hi = (i + h + 1).min(n);
            let w = (hi - lo) as f64;
            let mut trace = 0.0;
            for c in 0..3 {
                let m: f64 = (lo..hi).map(|k| x[[k, c]]).sum::<f64>() / w;
                let ss: f64 = (lo..hi).map(|k| (x[[k, c]] - m).powi(2)).sum();
                trace += ss / (w - 1.0);
                assert!((mean[i][c] - m).abs() <= 1e-9 * m.abs(), "mean {i} {c}");
            }
            assert!(
                (var[i] - trace).abs() <= 1e-9 * trace.max(1.0),
                "h {h}, i {i}: {} vs {trace}",
                var[i]
            );
        }
    }
}

#[test]
fn rest_levels_are_the_trace_of_the_noise_covariance() {
    // session(): accelerometer noise 0.01 per axis, gyroscope 0.005 (the pseudo
    // noise has unit variance), so the traces are 3e-4 and 7.5e-5. The level is
    // the median of window traces over the 1 s initial rest: each trace has a
    // relative std of sqrt(2 / (3 * 50)) = 0.12 (three axes, 50 dof each), and
    // the median of a few nearly independent windows stays within 3 of those.
    let (t, a, g) = session();
    let valid = Array1::from_elem(t.len(), true);
    let r = static_intervals(
        t.view(),
        a.view(),
        Some(g.view()),
        valid.view(),
        &StaticOptions::default(),
    )
    .unwrap();
    assert!(r.initial_rest.is_some());
    let ratio_a = r.accel_level / 3e-4;
    let ratio_g = r.gyro_level.unwrap() / 7.5e-5;
    assert!(
        (ratio_a - 1.0).abs() < 0.36,
        "accel level {} (ratio {ratio_a})",
        r.accel_level
    );
    assert!(
        (ratio_g - 1.0).abs() < 0.36,
        "gyro level {:?} (ratio {ratio_g})",
        r.gyro_level
    );
}
