//! Where the rest level and the rest bias come from: the initial rest measured
//! from the first timestamp (whatever the clock's origin), or, with no initial
//! rest, the quietest windows of the recording.

use ndarray::{Array1, Array2};

use super::tests::{noise, session};
use super::*;

#[test]
fn shifting_the_clock_changes_nothing() {
    // Timestamps from a device clock rarely start at 0: the initial rest is the
    // first `initial_rest` seconds after t[0], not before t = initial_rest.
    let (t, a, g) = session();
    let valid = Array1::from_elem(t.len(), true);
    let opts = StaticOptions {
        min_rest: 0.5,
        ..Default::default()
    };
    let r0 = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
    assert!(r0.initial_rest.is_some());
    for shift in [1024.0, 1.7e5] {
        let ts = t.mapv(|x| x + shift);
        let r = static_intervals(ts.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
        assert_eq!(r.initial_rest, r0.initial_rest, "shift {shift}");
        assert_eq!(r.intervals, r0.intervals, "shift {shift}");
        assert_eq!(r.groups, r0.groups, "shift {shift}");
        // Same data, same windows: the levels agree to rounding.
        assert!((r.accel_level / r0.accel_level - 1.0).abs() < 1e-9);
        assert!((r.gyro_level.unwrap() / r0.gyro_level.unwrap() - 1.0).abs() < 1e-9);
    }
}

/// 100 Hz, 10 s, starting in motion: turns about y at a rate 3 sin(pi u) rad/s
/// (u the fraction of the turn) over 0-3 s and 5-8 s, rests over 3-5 s and 8-10 s.
/// Motion is 60 % of the samples: a rest bias taken from anything but the quiet
/// windows lands on a turn rate.
fn starts_moving() -> (Array1<f64>, Array2<f64>, Array2<f64>) {
    let n = 1000;
    let t = Array1::from_shape_fn(n, |i| i as f64 * 0.01);
    let mut st = 11u64;
    let mut a = Array2::zeros((n, 3));
    let mut g = Array2::zeros((n, 3));
    let pi = std::f64::consts::PI;
    // (rate, tilt of the accelerometer) of a 3 s turn starting at t0: the tilt
    // only needs to move during the turn and differ between the rests.
    let turn = |s: f64, t0: f64| -> (f64, f64) {
        let u = ((s - t0) / 3.0).clamp(0.0, 1.0);
        let rate = if s >= t0 && u < 1.0 {
            3.0 * (pi * u).sin()
        } else {
            0.0
        };
        (rate, 0.3 * (1.0 - (pi * u).cos()))
    };
    for i in 0..n {
        let s = t[i];
        let (r1, a1) = turn(s, 0.0);
        let (r2, a2) = turn(s, 5.0);
        let ang = a1 + a2;
        a[[i, 0]] = 9.81 * ang.sin() + 0.01 * noise(&mut st);
        a[[i, 1]] = 0.01 * noise(&mut st);
        a[[i, 2]] = 9.81 * ang.cos() + 0.01 * noise(&mut st);
        g[[i, 0]] = 0.005 * noise(&mut st);
        g[[i, 1]] = r1 + r2 + 0.005 * noise(&mut st);
        g[[i, 2]] = 0.005 * noise(&mut st);
    }
    (t, a, g)
}

#[test]
fn without_an_initial_rest_the_bias_comes_from_the_quiet_windows() {
    let (t, a, g) = starts_moving();
    let valid = Array1::from_elem(t.len(), true);
    let opts = StaticOptions::default();
    let r = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
    assert_eq!(r.initial_rest, None);
    // Both rests are found, each inside its true span (less half a window at each
    // edge, 0.25 s, and the turn's slow start and end) and at least 1 s long.
    assert_eq!(r.intervals.len(), 2, "{:?}", r.intervals);
    for (&(s, e), (lo, hi)) in r.intervals.iter().zip([(3.0, 5.0), (8.0, 10.0)]) {
        assert!(t[s] >= lo - 0.3 && t[e - 1] <= hi, "{s}..{e}");
        assert!(t[e - 1] - t[s] >= 1.0, "{s}..{e}");
    }
    // The gyroscope rest level is the noise: trace of a covariance of three axes of
    // std 0.005 rad/s, 7.5e-5 (rad/s)^2; a low quantile of window variances of ~50
    // samples reads it within a few tens of percent, a turn rate would read it
    // orders of magnitude higher.
    let level = r.gyro_level.unwrap();
    assert!((3.0e-5..1.5e-4).contains(&level), "{level}");
}

/// The trace of the accelerometer noise covariance of both sessions (0.01 per
/// axis): the level should read it. A low quantile of window traces of ~50
/// samples (relative std sqrt(2 / 150) = 0.12) stays within 3 of those std.
const ACCEL_TRACE: f64 = 3e-4;

#[test]
fn accelerometer_alone_starting_in_motion_takes_the_level_from_the_quiet_windows() {
    let (t, a, _) = starts_moving();
    let valid = Array1::from_elem(t.len(), true);
    let r = static_intervals(
        t.view(),
        a.view(),
        None,
        valid.view(),
        &StaticOptions::default(),
    )
    .unwrap();
    assert_eq!(r.initial_rest, None);
    assert_eq!(r.gyro_level, None);
    let ratio = r.accel_level / ACCEL_TRACE;
    assert!(
        (ratio - 1.0).abs() < 0.36,
        "accel level {} (ratio {ratio})",
        r.accel_level
    );
    assert_eq!(r.intervals.len(), 2, "{:?}", r.intervals);
}

#[test]
fn shaken_without_rotation_at_the_start_is_not_an_initial_rest() {
    // The first 2 s the accelerometer is shaken (0.3 m/s^2 per axis, a variance
    // 900 times the rest noise) while the gyroscope is quiet: the head is not a
    // rest, so neither sensor's level may come from it.
    let (t, mut a, g) = session();
    let mut st = 5u64;
    for i in 0..200 {
        for c in 0..3 {
            a[[i, c]] += 0.3 * noise(&mut st);
        }
    }
    let valid = Array1::from_elem(t.len(), true);
    let opts = StaticOptions {
        min_rest: 0.5,
        ..Default::default()
    };
    let r = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
    assert_eq!(r.initial_rest, None);
    let ratio = r.accel_level / ACCEL_TRACE;
    assert!(
        (ratio - 1.0).abs() < 0.36,
        "accel level {} (ratio {ratio})",
        r.accel_level
    );
    for &(s, _) in &r.intervals {
        assert!(t[s] >= 2.0, "{:?}", r.intervals);
    }
}

#[test]
fn an_initial_rest_shorter_than_a_window_does_not_set_the_level() {
    // initial_rest 0.3 s holds fewer samples than one 0.5 s window: the level
    // comes from the quiet windows and no initial rest is reported, although the
    // recording does start with a long rest.
    let (t, a, g) = session();
    let valid = Array1::from_elem(t.len(), true);
    let opts = StaticOptions {
        min_rest: 0.5,
        initial_rest: 0.3,
        ..Default::default()
    };
    let r = static_intervals(t.view(), a.view(), Some(g.view()), valid.view(), &opts).unwrap();
    assert_eq!(r.intervals[0].0, 0, "{:?}", r.intervals);
    assert_eq!(r.initial_rest, None);
}
