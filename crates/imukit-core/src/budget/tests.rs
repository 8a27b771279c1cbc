//! Closed forms of the static error growth, symmetry, and block consistency.

use approx::assert_relative_eq;
use ndarray::{arr1, Array2, Array4};

use super::*;

const G: f64 = 9.8;

/// A triad with M = I in the given attitude, turning at `rate` (rad/s, body).
fn triad(rate: [f64; 3]) -> Strapdown {
    let c0 = rotation(&nalgebra::Vector3::new(0.1, -0.2, 0.3));
    let c0 = Array2::from_shape_fn((3, 3), |(i, j)| c0[(i, j)]);
    let eye = Array2::eye(3);
    Strapdown::new(
        c0.view(),
        arr1(&rate).view(),
        arr1(&[0.0, 0.0, G]).view(),
        arr1(&[0.0, 5e-5, 5e-5]).view(),
        eye.view(),
        eye.view(),
    )
    .unwrap()
}

/// Covariance over the 12 parameters of a triad with only the biases uncertain.
fn bias_cov(s: f64) -> Array2<f64> {
    let mut c = Array2::zeros((12, 12));
    for i in 0..3 {
        c[[4 * i + 3, 4 * i + 3]] = s * s;
    }
    c
}

#[test]
fn static_bias_and_noise_follow_the_closed_forms() {
    let model = triad([0.0; 3]);
    let z12 = Array2::zeros((12, 12));
    let (sa, sg) = (2e-3, 1e-5); // m/s^2, rad/s
    let (qa, qg) = (1e-6, 1e-10); // PSDs, (m/s^2)^2/Hz, (rad/s)^2/Hz
    let (dt, steps) = (0.05, 1200);
    let t = dt * steps as f64;
    let psd_a = Array2::eye(3) * qa;
    let psd_g = Array2::eye(3) * qg;
    let acc = covariance_budget(
        &model,
        &ErrorSources {
            cov_a: bias_cov(sa).view(),
            cov_g: z12.view(),
            psd_a: psd_a.view(),
            psd_g: Array2::zeros((3, 3)).view(),
        },
        dt,
        steps,
    )
    .unwrap();
    let gyr = covariance_budget(
        &model,
        &ErrorSources {
            cov_a: z12.view(),
            cov_g: bias_cov(sg).view(),
            psd_a: Array2::zeros((3, 3)).view(),
            psd_g: psd_g.view(),
        },
        dt,
        steps,
    )
    .unwrap();
    let v = |b: &CovarianceBudget, src: usize, j: usize| b.variance[[src, steps, j]];
    for j in 0..3 {
        // Accelerometer bias: dv = df t, dp = df t^2 / 2 (isotropic, so any attitude).
        assert_relative_eq!(v(&acc, 0, 3 + j), sa * sa * t * t, max_relative = 1e-12);
        assert_relative_eq!(
            v(&acc, 0, 6 + j),
            sa * sa * t.powi(4) / 4.0,
            max_relative = 1e-12
        );
        assert_eq!(v(&acc, 0, j), 0.0);
        // Velocity random walk: q t and q t^3 / 3.
        assert_relative_eq!(v(&acc, 2, 3 + j), qa * t, max_relative = 1e-12);
        assert_relative_eq!(
            v(&acc, 2, 6 + j),
            qa * t.powi(3) / 3.0,
            max_relative = 1e-12
        );
        // Gyroscope bias and angle random walk on the attitude.
        assert_relative_eq!(v(&gyr, 1, j), sg * sg * t * t, max_relative = 1e-12);
        assert_relative_eq!(v(&gyr, 3, j), qg * t, max_relative = 1e-12);
    }
    // Tilt couples through gravity: dv_E = -g int psi_N, dv_N = g int psi_E.
    for j in 3..5 {
        assert_relative_eq!(
            v(&gyr, 1, j),
            G * G * sg * sg * t.powi(4) / 4.0,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            v(&gyr, 1, j + 3),
            G * G * sg * sg * t.powi(6) / 36.0,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            v(&gyr, 3, j),
            G * G * qg * t.powi(3) / 3.0,
            max_relative = 1e-12
        );
        assert_relative_eq!(
            v(&gyr, 3, j + 3),
            G * G * qg * t.powi(5) / 20.0,
            max_relative = 1e-12
        );
    }
    assert_eq!(v(&gyr, 1, 5), 0.0);
}

#[test]
fn rotating_covariance_is_symmetric_psd_and_isotropic_noise_ignores_the_turn() {
    let turning = triad([0.3, -0.2, 0.5]);
    let still = triad([0.0; 3]);
    let mut cov = bias_cov(1e-3);
    for i in 0..12 {
        cov[[i, i]] += 1e-8 * (1 + i) as f64;
    }
    cov[[0, 5]] = 3e-9;
    cov[[5, 0]] = 3e-9;
    let psd = Array2::eye(3) * 1e-8;
    let run = |m: &Strapdown| {
        covariance_budget(
            m,
            &ErrorSources {
                cov_a: cov.view(),
                cov_g: cov.view(),
                psd_a: psd.view(),
                psd_g: psd.view(),
            },
            0.03,
            1000,
        )
        .unwrap()
    };
    let (b, s) = (run(&turning), run(&still));
    for src in 0..4 {
        let p = nalgebra::DMatrix::from_fn(9, 9, |i, j| b.covariance[[src, i, j]]);
        let scale = p.diagonal().max();
        assert!(scale > 0.0);
        assert_relative_eq!(
            (&p - p.transpose()).abs().max(),
            0.0,
            epsilon = 1e-13 * scale
        );
        let w = p.symmetric_eigen().eigenvalues;
        assert!(
            w.min() > -1e-12 * scale,
            "source {src}: eigenvalue {}",
            w.min()
        );
    }
    // An isotropic PSD is the same in every frame: the noise sources do not see the turn.
    for src in 2..4 {
        for j in 0..9 {
            assert_relative_eq!(
                b.variance[[src, 1000, j]],
                s.variance[[src, 1000, j]],
                max_relative = 1e-11
            );
        }
    }
    // The calibration sources do (the errors are modulated by the rotation).
    assert!(
        (b.variance[[0, 1000, 3]] - s.variance[[0, 1000, 3]]).abs()
            > 1e-3 * s.variance[[0, 1000, 3]]
    );
}

#[test]
fn monte_carlo_static_bias_is_exact_and_blocks_chain() {
    let model = triad([0.0; 3]);
    let runs = 5;
    let mut ta = Array2::zeros((runs, 12));
    for r in 0..runs {
        ta[[r, 3]] = 1e-3 * (r as f64 - 1.7); // x-bias error of each run
    }
    let tg = Array2::zeros((runs, 12));
    let z3 = Array2::zeros((3, 3));
    let x0 = Array2::zeros((runs, 9));
    let (dt, steps) = (0.1, 40);
    let one = monte_carlo_steps(
        &model,
        &Ensemble {
            theta_a: ta.view(),
            theta_g: tg.view(),
            root_a: z3.view(),
            root_g: z3.view(),
        },
        Block {
            dt,
            first: 0,
            steps,
        },
        None,
        x0.view(),
    )
    .unwrap();
    // Body x is C0[:, 0] in nav: dv = -C0 e_x db t, dp = -C0 e_x db t^2 / 2 (trapezoid exact).
    let t = dt * steps as f64;
    for r in 0..runs {
        for j in 0..3 {
            let dir = -model.c0[(j, 0)] * ta[[r, 3]];
            assert_relative_eq!(
                one.state[[r, 3 + j]],
                dir * t,
                max_relative = 1e-12,
                epsilon = 1e-18
            );
            assert_relative_eq!(
                one.state[[r, 6 + j]],
                dir * t * t / 2.0,
                max_relative = 1e-12,
                epsilon = 1e-18
            );
        }
    }
    // With noise and a turn, two blocks give exactly one call.
    let turning = triad([0.2, 0.1, -0.4]);
    let tg = ta.clone() * 1e-2;
    let root = Array2::eye(3) * 1e-3;
    let noise = Array4::from_shape_fn((steps, 2, runs, 3), |(k, s, r, i)| {
        ((k * 31 + s * 17 + r * 7 + i) as f64 * 0.618).sin()
    });
    let mc = |first: usize, n: usize, x: &Array2<f64>| {
        let w = noise.slice(ndarray::s![first..first + n, .., .., ..]);
        monte_carlo_steps(
            &turning,
            &Ensemble {
                theta_a: ta.view(),
                theta_g: tg.view(),
                root_a: root.view(),
                root_g: root.view(),
            },
            Block {
                dt,
                first,
                steps: n,
            },
            Some(w),
            x.view(),
        )
        .unwrap()
    };
    let whole = mc(0, steps, &x0);
    let a = mc(0, 15, &x0);
    let b = mc(15, steps - 15, &a.state);
    assert_eq!(whole.state, b.state);
    assert_eq!(whole.std.slice(ndarray::s![15.., ..]), b.std);
    assert_eq!(whole.std.slice(ndarray::s![..15, ..]), a.std);
}
