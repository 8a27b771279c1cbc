//! The motion integration, its Jacobians, the fit and the scale search of
//! [`super`] against finite differences, closed forms and straightforward references.

use super::*;
use ndarray::{Array1, Array2};

/// A rate of changing direction (so the coning term matters) sampled at 100 Hz.
fn session() -> (Array1<f64>, Array2<f64>) {
    let n = 401;
    let t = Array1::from_shape_fn(n, |i| i as f64 * 0.01);
    let y = Array2::from_shape_fn((n, 3), |(i, c)| {
        let s = t[i];
        match c {
            0 => 1.5 * (2.0 * s).sin(),
            1 => 0.8 * (3.0 * s).cos(),
            _ => 0.5 + 0.3 * s,
        }
    });
    (t, y)
}

fn sampled(step: f64, n: usize) -> (Array1<f64>, Array2<f64>) {
    let t = Array1::from_shape_fn(n, |i| i as f64 * step);
    let y = Array2::from_shape_fn((n, 3), |(i, c)| {
        let s = t[i];
        match c {
            0 => 1.5 * (2.0 * s).sin(),
            1 => 0.8 * (3.0 * s).cos(),
            _ => 0.5 + 0.3 * s,
        }
    });
    (t, y)
}

#[test]
fn integration_converges_at_second_order_in_the_sample_interval() {
    // The sampled rate is a piecewise-linear image of a smooth one, so the error
    // against a 40x finer sampling must fall 4x per halving of the interval.
    let id = Matrix3::identity();
    let (tf, yf) = sampled(0.00025, 16001);
    let (rf, _) = integrate_motion(&tf.view(), &yf.view(), &id, 0, 16000, false);
    let err = |step: f64, n: usize| {
        let (t, y) = sampled(step, n);
        let (r, _) = integrate_motion(&t.view(), &y.view(), &id, 0, n - 1, false);
        (r - rf).abs().max()
    };
    let (e1, e2) = (err(0.01, 401), err(0.005, 801));
    assert!(e1 < 1e-4 && (e1 / e2 - 4.0).abs() < 0.5, "{e1} {e2}");
}

#[test]
fn integration_is_exact_for_a_rate_of_fixed_axis() {
    // Any magnitude profile about one axis: the rotation is Exp(axis * integral).
    let n = 301;
    let t = Array1::from_shape_fn(n, |i| i as f64 * 0.01 + 0.002 * ((i * 7) % 3) as f64);
    let axis = Vector3::new(0.3, -0.5, 0.81).normalize();
    let y = Array2::from_shape_fn((n, 3), |(i, c)| axis[c] * (3.0 * t[i]).sin() * 2.0);
    let (r, _) = integrate_motion(&t.view(), &y.view(), &Matrix3::identity(), 0, n - 1, false);
    let mut angle = 0.0;
    for j in 0..n - 1 {
        angle += 0.5 * (t[j + 1] - t[j]) * 2.0 * ((3.0 * t[j]).sin() + (3.0 * t[j + 1]).sin());
    }
    let (exact, _) = exp_and_right_jacobian(&(axis * angle));
    assert!((r - exact).abs().max() < 1e-12);
}

#[test]
fn jacobian_matches_finite_differences() {
    let (t, y) = session();
    let theta = [1.01, 0.02, -0.01, 0.005, 0.98, 0.015, -0.02, 0.01, 1.03];
    let tm = Matrix3::from_row_slice(&theta);
    let (r, g) = integrate_motion(&t.view(), &y.view(), &tm, 10, 350, true);
    for p in 0..9 {
        let h = 1e-6;
        let mut tp = theta;
        tp[p] += h;
        let mut tn = theta;
        tn[p] -= h;
        let (rp, _) = integrate_motion(
            &t.view(),
            &y.view(),
            &Matrix3::from_row_slice(&tp),
            10,
            350,
            false,
        );
        let (rn, _) = integrate_motion(
            &t.view(),
            &y.view(),
            &Matrix3::from_row_slice(&tn),
            10,
            350,
            false,
        );
        let dm = r.transpose() * (rp - rn) / (2.0 * h);
        let fd = Vector3::new(dm[(2, 1)], dm[(0, 2)], dm[(1, 0)]);
        assert!(
            (fd - g.column(p)).abs().max() < 1e-6,
            "param {p}: {fd} vs {}",
            g.column(p)
        );
    }
}

#[test]
fn offset_jacobian_matches_finite_differences() {
    let (t, y) = session();
    let a = Array2::from_shape_fn(y.dim(), |(i, c)| 9.8 * ((i as f64) * 0.01 + c as f64).cos());
    let tm = Matrix3::new(1.01, 0.02, -0.01, 0.005, 0.98, 0.015, -0.02, 0.01, 1.03);
    let (r, g) = offset_jacobian(&t.view(), &y.view(), &a.view(), &tm, 10, 350);
    for p in 0..12 {
        let h = 1e-6;
        let shift = |sign: f64| {
            let mut yy = y.clone();
            for j in 0..yy.nrows() {
                if p < 3 {
                    yy[[j, p]] -= sign * h;
                } else {
                    let (i, k) = ((p - 3) / 3, (p - 3) % 3);
                    yy[[j, i]] -= sign * h * a[[j, k]];
                }
            }
            integrate_motion(&t.view(), &yy.view(), &tm, 10, 350, false).0
        };
        let dm = r.transpose() * (shift(1.0) - shift(-1.0)) / (2.0 * h);
        let fd = Vector3::new(dm[(2, 1)], dm[(0, 2)], dm[(1, 0)]);
        assert!(
            (fd - g.column(p)).abs().max() < 1e-6,
            "param {p}: {fd} vs {}",
            g.column(p)
        );
    }
}

#[test]
fn fit_recovers_scale_and_misalignment() {
    // Rests in varied orientations joined by rotations; the true rate is integrated
    // by the same integrator, the "raw" is M_g w; gravity directions follow.
    let mtrue = Matrix3::new(1.02, 0.01, -0.015, -0.008, 0.97, 0.02, 0.012, -0.01, 1.04);
    let per = 200;
    let k = 12;
    let n = k * per + 1;
    let t = Array1::from_shape_fn(n, |i| i as f64 * 0.01);
    let mut w = Array2::zeros((n, 3));
    for i in 0..n {
        let m = i / per;
        let s = (i % per) as f64 / per as f64;
        let amp = (std::f64::consts::PI * s).sin() * 1.5;
        let axis = Vector3::new(
            (m as f64 * 1.3).sin(),
            (m as f64 * 0.7).cos(),
            0.6 + 0.3 * (m % 3) as f64,
        )
        .normalize();
        for c in 0..3 {
            w[[i, c]] = amp * axis[c];
        }
    }
    let mut raw = Array2::zeros((n, 3));
    for i in 0..n {
        let v = mtrue * row(&w.view(), i);
        for c in 0..3 {
            raw[[i, c]] = v[c];
        }
    }
    let spans: Vec<(usize, usize)> = (0..k).map(|m| (m * per, (m + 1) * per)).collect();
    let rots = rotations_over(t.view(), w.view(), &spans).unwrap();
    let mut u = Vector3::new(0.1, -0.2, 1.0).normalize();
    let mut uf = Array2::zeros((k, 3));
    let mut ut = Array2::zeros((k, 3));
    for (m, rot) in rots.iter().enumerate() {
        let next = rot.transpose() * u;
        for c in 0..3 {
            uf[[m, c]] = u[c];
            ut[[m, c]] = next[c];
        }
        u = next;
    }
    let sigma = Array1::from_elem(k, 1e-3);
    let motions = Motions {
        t: t.view(),
        y: raw.view(),
        spans,
        u_from: uf.view(),
        u_to: ut.view(),
        sigma: sigma.view(),
    };
    let theta0 = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
    let fit = fit_gyroscope(&motions, &theta0, 100).unwrap();
    let tinv = mtrue.try_inverse().unwrap();
    for a in 0..3 {
        for b in 0..3 {
            assert!((fit.theta[3 * a + b] - tinv[(a, b)]).abs() < 1e-8, "{a}{b}");
        }
    }
    assert!(fit.covariance.is_some());
}

/// The straightforward evaluation the fast path restructures: each step's
/// `Exp` by the matrix power series, `R_j J_r(phi_j)` applied to every column of
/// `d phi_j / d T` as written, the offset derivative through `T B_j` with
/// `B_j = [I | e_i a_j^T]`.
fn reference(
    t: &Array1<f64>,
    y: &Array2<f64>,
    a: &Array2<f64>,
    tm: &Matrix3<f64>,
    (start, end): (usize, usize),
) -> (
    Matrix3<f64>,
    nalgebra::SMatrix<f64, 3, 9>,
    nalgebra::SMatrix<f64, 3, 12>,
) {
    let series = |phi: &Vector3<f64>| {
        let k = skew(phi);
        let (mut term, mut sum) = (Matrix3::identity(), Matrix3::identity());
        for n in 1..30 {
            term = term * k / n as f64;
            sum += term;
        }
        sum
    };
    let b_of = |j: usize| {
        let mut b = nalgebra::SMatrix::<f64, 3, 12>::zeros();
        for i in 0..3 {
            b[(i, i)] = 1.0;
            for k in 0..3 {
                b[(i, 3 + 3 * i + k)] = a[[j, k]];
            }
        }
        b
    };
    let mut r = Matrix3::identity();
    let mut h = nalgebra::SMatrix::<f64, 3, 9>::zeros();
    let mut ho = nalgebra::SMatrix::<f64, 3, 12>::zeros();
    for j in start..end {
        let (y0, y1) = (row(&y.view(), j), row(&y.view(), j + 1));
        let (w0, w1) = (tm * y0, tm * y1);
        let dt = t[j + 1] - t[j];
        let c = dt * dt / 12.0;
        let phi = (w0 + w1) * (0.5 * dt) + w0.cross(&w1) * c;
        r *= series(&phi);
        let jr = exp_and_right_jacobian(&phi).1;
        let rj = r * jr;
        for p in 0..9 {
            let (ai, b) = (p / 3, p % 3);
            let ea = Vector3::ith(ai, 1.0);
            let d = ea * (0.5 * dt * (y0[b] + y1[b]))
                + ea.cross(&w1) * (c * y0[b])
                + w0.cross(&ea) * (c * y1[b]);
            let mut col = h.column_mut(p);
            col += rj * d;
        }
        let (tb0, tb1) = (tm * b_of(j), tm * b_of(j + 1));
        ho -= rj * ((tb0 + tb1) * (0.5 * dt) + (skew(&w0) * tb1 - skew(&w1) * tb0) * c);
    }
    (r, r.transpose() * h, r.transpose() * ho)
}

#[test]
fn fast_integration_matches_the_straightforward_reference() {
    // Rounding only: the rotation to a few ulps over 340 steps, the derivatives
    // (entries up to ~10) to 1e-12 of their largest entry.
    let (t, y) = session();
    let a = Array2::from_shape_fn(y.dim(), |(i, c)| 9.8 * ((i as f64) * 0.01 + c as f64).cos());
    for tm in [
        Matrix3::new(1.01, 0.02, -0.01, 0.005, 0.98, 0.015, -0.02, 0.01, 1.03),
        Matrix3::identity() * 25.0, // steps beyond the series band (|phi| > 0.2 rad)
    ] {
        let (r_ref, g_ref, o_ref) = reference(&t, &y, &a, &tm, (10, 350));
        let (r, g) = integrate_motion(&t.view(), &y.view(), &tm, 10, 350, true);
        let (r_only, _) = integrate_motion(&t.view(), &y.view(), &tm, 10, 350, false);
        let (r_off, o) = offset_jacobian(&t.view(), &y.view(), &a.view(), &tm, 10, 350);
        assert_eq!(
            r, r_only,
            "the rotation must not depend on the Jacobian being asked"
        );
        assert_eq!(r, r_off);
        assert!(
            (r - r_ref).abs().max() < 1e-13,
            "{}",
            (r - r_ref).abs().max()
        );
        let scale = g_ref.abs().max();
        assert!(
            (g - g_ref).abs().max() < 1e-12 * scale,
            "{}",
            (g - g_ref).abs().max()
        );
        let scale = o_ref.abs().max();
        assert!(
            (o - o_ref).abs().max() < 1e-12 * scale,
            "{}",
            (o - o_ref).abs().max()
        );
    }
}

#[test]
fn least_cost_search_finds_the_argmin_of_all_costs() {
    // Motions of the integrator's own rotations; candidates include exact ties
    // (duplicates) and non-finite ones: the pruned search must name the first
    // least full cost, as evaluating every candidate does.
    let (t, w) = sampled(0.01, 1201);
    let spans: Vec<(usize, usize)> = (0..6).map(|m| (m * 200, m * 200 + 150)).collect();
    let rots = rotations_over(t.view(), w.view(), &spans).unwrap();
    let k = spans.len();
    let mut uf = Array2::zeros((k, 3));
    let mut ut = Array2::zeros((k, 3));
    for (m, rot) in rots.iter().enumerate() {
        let u = Vector3::new(0.3 * m as f64, -0.2, 1.0).normalize();
        let next = rot.transpose() * u;
        for c in 0..3 {
            uf[[m, c]] = u[c];
            ut[[m, c]] = next[c];
        }
    }
    let sigma = Array1::from_elem(k, 1e-2);
    let motions = Motions {
        t: t.view(),
        y: w.view(),
        spans,
        u_from: uf.view(),
        u_to: ut.view(),
        sigma: sigma.view(),
    };
    let mut cands: Vec<[f64; 9]> = (0..41)
        .map(|i| {
            let s = 10f64.powf(-2.0 + i as f64 * 0.1);
            [s, 0.0, 0.0, 0.0, s * 1.01, 0.0, 0.01 * s, 0.0, s]
        })
        .collect();
    cands.push(cands[20]); // a tie after its first occurrence
    cands.insert(3, [f64::NAN; 9]);
    let brute = |cands: &[[f64; 9]]| {
        let mut best = (f64::INFINITY, None);
        for (i, c) in cands.iter().enumerate() {
            let cost = motions.residuals(c).unwrap().norm_squared();
            if cost < best.0 {
                best = (cost, Some(i));
            }
        }
        best.1
    };
    let found = motions.first_least_cost(&cands).unwrap();
    assert_eq!(found, brute(&cands));
    assert!(found.is_some());
    assert_eq!(motions.first_least_cost(&[[f64::NAN; 9]]).unwrap(), None);
    // Near-optimal candidates whose first motion ranks them differently from their
    // full cost: the bound must never drop the one that wins.
    let mut state = 12345u64;
    let mut uniform = || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    for _ in 0..30 {
        let near: Vec<[f64; 9]> = (0..12)
            .map(|_| {
                let mut c = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
                c.iter_mut().for_each(|v| *v += 0.05 * uniform());
                c
            })
            .collect();
        assert_eq!(motions.first_least_cost(&near).unwrap(), brute(&near));
    }
    // The tie resolved to the earlier index whichever comes first in the search.
    let mut twice = vec![cands[21]; 2];
    twice.insert(1, cands[30]);
    assert_eq!(motions.first_least_cost(&twice).unwrap(), brute(&twice));
}
