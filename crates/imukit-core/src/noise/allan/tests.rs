//! Tests of the Allan variances: against the plain formulas of SP 1065, one-shot
//! and streamed, the accumulator's ring, and its refusals.

use super::*;
use ndarray::Array2;

/// Plain-formula reference on the phase (cumulative sum of the centred data).
fn reference(y: &[f64], m: usize, method: Method) -> f64 {
    let mean = y.iter().sum::<f64>() / y.len() as f64;
    let mut x = vec![0.0];
    for v in y {
        x.push(x.last().unwrap() + v - mean);
    }
    let n = x.len();
    let mf = m as f64;
    match method {
        Method::Overlapping => {
            let s: f64 = (0..n - 2 * m)
                .map(|j| (x[j + 2 * m] - 2.0 * x[j + m] + x[j]).powi(2))
                .sum();
            s / (2.0 * mf * mf * (n - 2 * m) as f64)
        }
        Method::Modified => {
            let s: f64 = (0..=n - 3 * m)
                .map(|j| {
                    (j..j + m)
                        .map(|i| x[i + 2 * m] - 2.0 * x[i + m] + x[i])
                        .sum::<f64>()
                        .powi(2)
                })
                .sum();
            s / (2.0 * mf.powi(4) * (n - 3 * m + 1) as f64)
        }
        Method::Total => {
            let star = |k: isize| -> f64 {
                let last = (n - 1) as isize;
                if k < 0 {
                    2.0 * x[0] - x[(-k) as usize]
                } else if k > last {
                    2.0 * x[n - 1] - x[(2 * last - k) as usize]
                } else {
                    x[k as usize]
                }
            };
            let mi = m as isize;
            let s: f64 = (1..n - 1)
                .map(|i| {
                    let i = i as isize;
                    (star(i - mi) - 2.0 * star(i) + star(i + mi)).powi(2)
                })
                .sum();
            s / (2.0 * mf * mf * (n - 2) as f64)
        }
    }
}

fn noise(n: usize, axes: usize) -> Array2<f64> {
    // A deterministic pseudo-random walk plus white part and a large bias.
    let mut state = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let mut walk = vec![0.0; axes];
    Array2::from_shape_fn((n, axes), |(_, a)| {
        walk[a] += 0.01 * next();
        3.0 + walk[a] + next()
    })
}

#[test]
fn all_methods_match_the_formula() {
    let x = noise(700, 2);
    for method in [Method::Overlapping, Method::Modified, Method::Total] {
        let ms: Vec<usize> = (1..=max_factor(700, method)).collect();
        let r = allan_variance(x.view(), &ms, method).unwrap();
        for (mi, &m) in ms.iter().enumerate() {
            for a in 0..2 {
                let want = reference(&x.column(a).to_vec(), m, method);
                let got = r.avar[[mi, a]];
                assert!(
                    (got - want).abs() <= 1e-11 * want,
                    "{method:?} m={m} axis {a}: {got} vs {want}"
                );
            }
        }
    }
}

#[test]
fn streaming_in_odd_chunks_is_bit_identical() {
    let n = 300_000;
    let x = noise(n, 2);
    for method in [Method::Overlapping, Method::Modified, Method::Total] {
        let ms = [1, 2, 7, 64, 1000, 20_000];
        let one = allan_variance(x.view(), &ms, method).unwrap();
        let mut acc = AllanAccumulator::new(&ms, 2, method).unwrap();
        let mut r = 0;
        for len in [1usize, 999, 70_000, 12_345, 150_000].iter().cycle() {
            let end = (r + len).min(n);
            acc.update(x.slice(ndarray::s![r..end, ..])).unwrap();
            r = end;
            if r == n {
                break;
            }
        }
        let streamed = acc.result();
        assert_eq!(one.n_terms, streamed.n_terms);
        for (a, b) in one.avar.iter().zip(streamed.avar.iter()) {
            assert_eq!(a.to_bits(), b.to_bits(), "{method:?}");
        }
    }
}

#[test]
fn ring_wraps_without_losing_values() {
    // Small factors and a long record: the ring (span + STEP) wraps many times.
    let n = 5 * STEP + 17;
    let x = noise(n, 1);
    let col = x.column(0).to_vec();
    for method in [Method::Overlapping, Method::Modified, Method::Total] {
        let ms = [1, 3, 50];
        let mut acc = AllanAccumulator::new(&ms, 1, method).unwrap();
        acc.update(x.view()).unwrap();
        let r = acc.result();
        for (mi, &m) in ms.iter().enumerate() {
            let want = reference(&col, m, method);
            assert!(
                (r.avar[[mi, 0]] - want).abs() <= 1e-10 * want,
                "{method:?} m={m}"
            );
        }
    }
}

#[test]
fn kept_cumulative_values_rebuild_the_sums() {
    let n = 100_000;
    let x = noise(n, 2);
    let mut acc = AllanAccumulator::new(&[1, 500], 2, Method::Overlapping).unwrap();
    acc.keep_cumulative(true);
    let mut s = Vec::new();
    for start in (0..n).step_by(30_000) {
        acc.update(x.slice(ndarray::s![start..(start + 30_000).min(n), ..]))
            .unwrap();
        s.extend(acc.take_cumulative());
    }
    let r = acc.result();
    s.extend(acc.take_cumulative());
    let s = Array2::from_shape_vec((n + 1, 2), s).unwrap();
    for (mi, m) in [1usize, 500].into_iter().enumerate() {
        let a = s.slice(ndarray::s![2 * m.., ..]);
        let b = s.slice(ndarray::s![m..n + 1 - m, ..]);
        let c = s.slice(ndarray::s![..n + 1 - 2 * m, ..]);
        let sums = second_difference_squares(a, b, c).unwrap();
        for (ax, sum) in sums.iter().enumerate() {
            let v = sum / (2.0 * (m * m) as f64 * (n + 1 - 2 * m) as f64);
            assert!((v - r.avar[[mi, ax]]).abs() <= 1e-13 * v);
        }
    }
}

#[test]
fn modified_from_stored_cumulative_values() {
    let n = 50_000;
    let m = 300;
    let x = noise(n, 1);
    let mut acc = AllanAccumulator::new(&[m], 1, Method::Modified).unwrap();
    acc.keep_cumulative(true);
    acc.update(x.view()).unwrap();
    let r = acc.result();
    let s = Array2::from_shape_vec((n + 1, 1), acc.take_cumulative()).unwrap();
    let last = n + 1 - 3 * m;
    // v_0 directly, then the recursion for j = 1..=last (newest index t = j + 3m - 1).
    let v0 = second_difference_sums(
        s.slice(ndarray::s![2 * m..3 * m, ..]),
        s.slice(ndarray::s![m..2 * m, ..]),
        s.slice(ndarray::s![..m, ..]),
    )
    .unwrap();
    let mut v = v0.clone();
    let (t0, t1) = (3 * m, last + 3 * m);
    let sums = modified_recursion(
        s.slice(ndarray::s![t0..t1, ..]),
        s.slice(ndarray::s![t0 - m..t1 - m, ..]),
        s.slice(ndarray::s![t0 - 2 * m..t1 - 2 * m, ..]),
        s.slice(ndarray::s![t0 - 3 * m..t1 - 3 * m, ..]),
        &mut v,
    )
    .unwrap();
    let mvar = (sums[0] + v0[0] * v0[0]) / (2.0 * (m as f64).powi(4) * (last + 1) as f64);
    // Without the recomputations the recursion drifts a little: 1e-10 is plenty.
    assert!(
        (mvar - r.avar[[0, 0]]).abs() <= 1e-10 * mvar,
        "{mvar} {}",
        r.avar[[0, 0]]
    );
}

#[test]
fn refusals_name_the_problem() {
    let x = noise(10, 1);
    let e = allan_variance(x.view(), &[5], Method::Overlapping).unwrap_err();
    assert!(e.to_string().contains("needs at least 11 samples"), "{e}");
    let mut y = x.clone();
    y[[4, 0]] = f64::NAN;
    let e = allan_variance(y.view(), &[1], Method::Overlapping).unwrap_err();
    assert!(e.to_string().contains("sample 4 of axis 0"), "{e}");
    assert!(AllanAccumulator::new(&[2, 2], 1, Method::Total).is_err());
}

#[test]
fn constant_data_has_zero_variance() {
    let x = Array2::from_elem((100, 1), 2.5);
    let r = allan_variance(x.view(), &[1, 4], Method::Overlapping).unwrap();
    assert!(r.avar.iter().all(|&v| v == 0.0));
}
