use super::*;
use crate::magnetic::test_support::Rng;
use crate::models::rows::AffineRows;
use ndarray::Array2;

const TRUTH: [f64; 9] = [1.08, 0.94, 1.03, 0.03, -0.02, 0.05, 12.0, -30.0, 4.5];

fn session(rng: &mut Rng, n: usize, sigma: f64, f: f64) -> Array2<f64> {
    let m = MagModel::from_params(&TRUTH).unwrap();
    let mut z = Array2::zeros((n, 3));
    for k in 0..n {
        let u = rng.vector(1.0).normalize();
        let r = m.forward(&(u * f)) + rng.vector(sigma);
        for c in 0..3 {
            z[[k, c]] = r[c];
        }
    }
    z
}

#[test]
fn estimates_lie_within_their_reported_uncertainty() {
    // 60 seeded sessions: the squared z-score of each parameter averages 1 when the
    // covariance is right; its mean over 60 runs has std sqrt(2/60) = 0.18.
    let mut rng = Rng::new(7);
    let mut z2 = [0.0; 9];
    let runs = 60;
    for _ in 0..runs {
        let z = session(&mut rng, 3000, 0.2, 48.0);
        let fit = fit_magnetometer(
            z.view(),
            &MagFitOptions {
                field_norm: Some(48.0),
                ..Default::default()
            },
        )
        .unwrap();
        let cov = fit.covariance.as_ref().unwrap();
        for p in 0..9 {
            z2[p] += (fit.theta[p] - TRUTH[p]).powi(2) / cov[p * 9 + p] / runs as f64;
        }
        assert!((fit.sigma / 0.2 - 1.0).abs() < 0.1, "{}", fit.sigma);
    }
    for (p, v) in z2.iter().enumerate() {
        assert!((0.5..1.6).contains(v), "parameter {p}: mean z^2 {v}");
    }
}

#[test]
fn a_disturbance_is_flagged_and_left_out() {
    let mut rng = Rng::new(3);
    let mut z = session(&mut rng, 4000, 0.2, 48.0);
    // A steel desk: 300 samples bent by 4 uT.
    for k in 1000..1300 {
        z[[k, 0]] += 4.0;
    }
    let fit = fit_magnetometer(
        z.view(),
        &MagFitOptions {
            field_norm: Some(48.0),
            ..Default::default()
        },
    )
    .unwrap();
    let flagged_inside = (1000..1300).filter(|&k| fit.flagged[k]).count();
    let flagged_outside = fit
        .flagged
        .iter()
        .enumerate()
        .filter(|(k, &f)| f && !(1000..1300).contains(k))
        .count();
    assert!(flagged_inside > 200, "{flagged_inside}");
    assert!(flagged_outside < 40, "{flagged_outside}");
    let cov = fit.covariance.unwrap();
    for p in 0..9 {
        let z = (fit.theta[p] - TRUTH[p]) / cov[p * 9 + p].sqrt();
        assert!(z.abs() < 4.5, "parameter {p}: z = {z}");
    }
}

#[test]
fn unknown_norm_gives_m_up_to_a_scale() {
    let mut rng = Rng::new(5);
    let z = session(&mut rng, 3000, 0.05, 48.0);
    let fit = fit_magnetometer(z.view(), &MagFitOptions::default()).unwrap();
    assert!(!fit.norm_known);
    // M is 48 times the truth (the norm taken as 1), b unchanged.
    for (p, (e, t)) in fit.theta.iter().zip(TRUTH).enumerate() {
        if p < 6 {
            assert!((e / 48.0 - t).abs() < 1e-3, "{p}");
        } else {
            assert!((e - t).abs() < 0.05, "{p}");
        }
    }
    assert!(fit.coverage > 0.95);
}

#[test]
fn nan_samples_are_flagged_not_fitted() {
    let mut rng = Rng::new(9);
    let mut z = session(&mut rng, 1000, 0.2, 48.0);
    z[[10, 1]] = f64::NAN;
    z[[500, 2]] = f64::INFINITY;
    let fit = fit_magnetometer(
        z.view(),
        &MagFitOptions {
            field_norm: Some(48.0),
            ..Default::default()
        },
    )
    .unwrap();
    assert!(fit.flagged[10] && fit.flagged[500] && !fit.finite[10]);
    assert!(fit.residuals[10].is_nan());
    assert!(fit.theta.iter().all(|v| v.is_finite()));
}

#[test]
fn compressed_problem_matches_the_full_one() {
    // The 10-row problem has the full problem's cost, gradient and normal matrix.
    let mut rng = Rng::new(1);
    let z = session(&mut rng, 500, 0.2, 48.0);
    let (v, _) = rows(&z.view()).unwrap();
    let th = DVector::from_column_slice(&[1.0, 1.0, 1.0, 0.0, 0.0, 0.0, 10.0, -28.0, 5.0]);
    let (rc, jc) = compressed(&th, &v, 48.0).unwrap();
    let model = MagModel::from_params(th.as_slice()).unwrap();
    let minv_t = model.m_inverse().transpose();
    let mut r = DVector::zeros(v.len());
    let mut j = DMatrix::zeros(v.len(), 9);
    for (k, zk) in v.iter().enumerate() {
        let (rk, jk) = sample_row(&minv_t, &model.compensate(zk), 48.0);
        r[k] = rk;
        for p in 0..9 {
            j[(k, p)] = jk[p];
        }
    }
    assert!((rc.norm_squared() / r.norm_squared() - 1.0).abs() < 1e-10);
    let (g, gc) = (j.transpose() * &r, jc.transpose() * &rc);
    assert!((g - gc).norm() < 1e-9 * (1.0 + j.norm() * r.norm()));
    let (n, nc) = (j.transpose() * &j, jc.transpose() * &jc);
    assert!((n.clone() - nc).norm() < 1e-9 * n.norm());
    // And the analytic row matches finite differences of the residual.
    let p0 = th.as_slice().to_vec();
    for p in 0..9 {
        let mut tp = p0.clone();
        tp[p] += 1e-6;
        let mp = MagModel::from_params(&tp).unwrap();
        let a = mp.compensate(&v[0]);
        let (rp, _) = sample_row(&minv_t, &a, 48.0);
        // weights held fixed: compare the raw norm change scaled by the fixed weight
        let s = (minv_t * (model.compensate(&v[0]).normalize())).norm();
        let fd = (a.norm() - model.compensate(&v[0]).norm()) / 1e-6 / s;
        let _ = rp;
        assert!(
            (fd - j[(0, p)]).abs() < 1e-4 * (1.0 + fd.abs()),
            "{p}: {fd} vs {}",
            j[(0, p)]
        );
    }
}

#[test]
fn a_nan_does_not_flag_its_block() {
    let mut w = vec![0.3; 64];
    w[5] = f64::NAN;
    let f = disturbance_flags(&w, 1.0, 5.0, 32);
    assert!(f[5] && f.iter().filter(|&&x| x).count() == 1);
    // a block whose finite mean leaves the band is flagged whole
    let mut v = vec![0.0; 64];
    v[32..].iter_mut().for_each(|x| *x = 1.0);
    let f = disturbance_flags(&v, 1.0, 5.0, 32);
    assert!(f[32..].iter().all(|&x| x) && !f[..32].iter().any(|&x| x));
}
