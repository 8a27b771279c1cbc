//! The edges of a rest next to a slow turn: the rest must stop where the turn starts.

use ndarray::{Array1, Array2};

use super::tests::noise;
use super::*;

/// 100 Hz: rest 3 s, a 10 s minimum-jerk turn of 1 rad about gravity (the
/// accelerometer does not see it), rest 3 s. Gyro noise 6e-4 rad/s per sample.
fn slow_turn_about_gravity() -> (Array1<f64>, Array2<f64>, Array2<f64>) {
    let (n_rest, n_turn) = (300, 1000);
    let n = 2 * n_rest + n_turn;
    let t = Array1::from_shape_fn(n, |i| i as f64 / 100.0);
    let mut st = 11u64;
    let accel = Array2::from_shape_fn((n, 3), |(_, c)| {
        [0.0, 0.0, 9.81][c] + 0.015 * noise(&mut st)
    });
    let gyro = Array2::from_shape_fn((n, 3), |(i, c)| {
        let u = (i as f64 - n_rest as f64) / n_turn as f64;
        // s'(u) = 30 u^2 (1 - u)^2, over T = 10 s, times phi = 1 rad
        let rate = if (0.0..1.0).contains(&u) && c == 2 {
            30.0 * u * u * (1.0 - u) * (1.0 - u) / 10.0
        } else {
            0.0
        };
        rate + 6e-4 * noise(&mut st)
    });
    (t, accel, gyro)
}

#[test]
fn a_rest_stops_where_a_slow_turn_about_gravity_starts() {
    let (t, a, g) = slow_turn_about_gravity();
    let valid = Array1::from_elem(t.len(), true);
    let r = static_intervals(
        t.view(),
        a.view(),
        Some(g.view()),
        valid.view(),
        &StaticOptions::default(),
    )
    .unwrap();
    assert_eq!(r.intervals.len(), 2, "{:?}", r.intervals);
    // The first 15 samples of the turn hold 10 u^3 = 3.4e-5 rad (u = 0.015), well under
    // the noise of the turn's integral (6e-4 * sqrt(1000) / 100 = 1.9e-4 rad). The
    // windowed statistic alone let the rest run ~100 samples (8 mrad) into the turn.
    let (first, second) = (r.intervals[0], r.intervals[1]);
    assert!(first.1 <= 300 + 15, "first rest ends at {}", first.1);
    assert!(second.0 + 15 >= 1300, "second rest starts at {}", second.0);
    // and the edges are not pulled in far into the rests either
    assert!(
        first.1 >= 300 - 40 && second.0 <= 1300 + 40,
        "{:?}",
        r.intervals
    );
}
