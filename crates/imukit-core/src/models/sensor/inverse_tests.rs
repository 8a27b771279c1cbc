//! The inverse map where Newton's fast path is not enough: strong
//! nonlinearities near the ends of the monotonic range (the slope goes to 0),
//! small gains, and monotonic maps with no end (the bracket must grow). The
//! round trip `input(output(x)) == x` must hold to the conditioning of the
//! inversion there.

use super::*;

/// Round trip over `xs`: |back - x| within the rounding of v (a few ulps of the
/// largest term of the polynomial) divided by the local slope, plus a few ulps
/// of x.
fn assert_round_trip(s: &Sensor, xs: impl Iterator<Item = f64>) -> usize {
    let p = *s.params();
    let mut n = 0;
    for x in xs {
        let v = s.nonlinearity(x);
        if !v.is_finite() {
            continue;
        }
        let back = s.input_one(s.output_one(x));
        let g = if x >= 0.0 { s.gain_pos } else { s.gain_neg };
        let scale = x.abs() * (g + x.abs() * (p.k2.abs() + x.abs() * p.k3.abs()));
        let slope = s.nonlinearity_slope(x);
        let tol_v = 16.0 * f64::EPSILON * (scale + p.bias.abs());
        let tol = tol_v / slope + 4.0 * f64::EPSILON * x.abs();
        if back.is_nan() {
            // Allowed only where v is within rounding of an end of the image of
            // the monotonic range (adding and removing the bias may step past it).
            assert!(
                (s.v_max - v).abs() <= tol_v || (v - s.v_min).abs() <= tol_v,
                "{p:?}: x = {x} gives NaN, v = {v} inside ({}, {})",
                s.v_min,
                s.v_max
            );
            continue;
        }
        assert!(
            (back - x).abs() <= tol,
            "{p:?}: x = {x}, back = {back}, error {:e} > {tol:e}",
            (back - x).abs()
        );
        n += 1;
    }
    n
}

/// Points spread over (lo, hi) and crowding towards both ends.
fn spread(lo: f64, hi: f64) -> impl Iterator<Item = f64> {
    let k = 400;
    (1..k).flat_map(move |i| {
        let f = i as f64 / k as f64;
        let edge = 10f64.powf(-(i as f64) / 40.0); // 1 down to 1e-10
        [
            lo + (hi - lo) * f,
            hi - (hi - lo) * edge,
            lo + (hi - lo) * edge,
        ]
    })
}

#[test]
fn round_trip_up_to_the_ends_of_a_bounded_range() {
    for (k2, k3, sf) in [
        (-0.1, 0.0, 0.0),
        (0.05, -0.02, 0.0),
        (-0.3, -0.05, -0.98),
        (0.2, -0.01, 1.5),
    ] {
        let s = Sensor::new(SensorParams {
            bias: 0.25,
            scale_factor: sf,
            k2,
            k3,
            ..Default::default()
        })
        .unwrap();
        let (lo, hi) = s.monotonic_range();
        assert!(lo.is_finite() || hi.is_finite());
        let lo = if lo.is_finite() { lo } else { -1e3 };
        let hi = if hi.is_finite() { hi } else { 1e3 };
        assert!(assert_round_trip(&s, spread(lo, hi)) > 1000);
    }
}

#[test]
fn round_trip_on_an_unbounded_range_far_from_zero() {
    // k3 > 0 with k2^2 < 3 g k3: one-to-one everywhere, so the bracket of the
    // safeguarded solver starts at v / g and doubles until it holds the root.
    // With k2 = +-0.5, k3 = 0.0838 (just above k2^2 / 3g, g = 0.995 on the negative side) the slope falls to
    // 0.995 - 0.25 / 0.2501 = 6e-4 at u = -+2, where Newton's fast path fails and
    // f(v / g) lies short of v: the bracket must grow on the negative (k2 > 0)
    // and on the positive (k2 < 0) side.
    for (k2, k3, sf) in [
        (0.0, 0.5, 0.0),
        (0.01, 2e-3, -0.9),
        (-0.2, 0.1, 0.0),
        (0.5, 0.0838, 0.0),
        (-0.5, 0.0838, 0.0),
    ] {
        let s = Sensor::new(SensorParams {
            scale_factor: sf,
            asymmetry: 0.01,
            k2,
            k3,
            ..Default::default()
        })
        .unwrap();
        assert_eq!(s.monotonic_range(), (f64::NEG_INFINITY, f64::INFINITY));
        // Magnitudes 1e-3 to 3e3 on both sides of zero.
        let xs = (-60i32..=60).map(|i| (i.abs() as f64 / 4.0).exp().copysign(i as f64) * 1e-3);
        assert!(assert_round_trip(&s, xs) > 100);
    }
}
