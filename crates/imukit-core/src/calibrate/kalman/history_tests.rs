//! The estimate history: none unless asked for, and bounded when asked for.

use ndarray::Array2;

use super::*;

fn run(history_len: usize) -> KalmanFilter {
    let k = 1000;
    // Inputs that tilt every axis; outputs the inputs themselves plus a bias.
    let zin = Array2::from_shape_fn((k, 3), |(r, c)| ((r * 3 + c) as f64 * 0.7).sin());
    let zout = Array2::from_shape_fn((k, 1), |(r, _)| zin[[r, 0]] + 0.1);
    let mut cfg = KalmanConfig::new(vec![0.01]);
    cfg.history_len = history_len;
    let mut f = KalmanFilter::new(cfg, Prior::Diffuse).unwrap();
    f.update(zin.view(), zout.view()).unwrap();
    f
}

#[test]
fn no_history_is_kept_when_none_is_asked_for() {
    let f = run(0);
    let h = f.history();
    assert!(h.index.is_empty() && h.estimate.is_empty() && h.std.is_empty());
}

#[test]
fn a_history_keeps_at_most_its_length_at_multiples_of_its_stride() {
    // Odd and even lengths: the thinning happens at a multiple of the new stride
    // (odd length) or between two (even length).
    for len in [3, 5, 7, 8] {
        let f = run(len);
        let h = f.history();
        let p = 4;
        assert!(!h.index.is_empty() && h.index.len() <= len, "{:?}", h.index);
        assert_eq!(h.estimate.len(), h.index.len() * p);
        assert_eq!(h.std.len(), h.index.len() * p);
        // Records sit at every sample whose count is a multiple of the stride
        // (the thinning keeps every other record and the stride doubles): all
        // of them, in order, up to the last sample.
        let expect: Vec<u64> = (1..=1000 / h.stride).map(|k| k * h.stride - 1).collect();
        assert_eq!(h.index, expect, "length {len}, stride {}", h.stride);
    }
}
