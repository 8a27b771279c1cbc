//! The promise of [`BlockSum`]: the order of additions depends only on the
//! absolute sample number, so any chunking of the same terms, through either
//! entry point, gives bit-identical totals. Checked on terms whose magnitudes
//! span 16 decades, where any change of the order of additions shows in the
//! last bits, and on terms of one magnitude, where a term counted twice or
//! dropped shows, with chunks that start and end off the lane and block grid.

use super::*;

/// Terms of magnitudes 1e-8 to 1e8 in a scrambled order (deterministic).
fn terms(n: usize) -> Vec<f64> {
    scrambled(n, 17)
}

/// Terms in (-0.5, 0.5) times 10^e, e uniform over `decades` values centred on 0.
fn scrambled(n: usize, decades: u64) -> Vec<f64> {
    let mut s = 0x9e37_79b9_7f4a_7c15u64;
    (0..n)
        .map(|_| {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            let u = (s >> 11) as f64 / (1u64 << 53) as f64;
            let e = ((s >> 3) % decades) as i32 - (decades / 2) as i32;
            (u - 0.5) * 10f64.powi(e)
        })
        .collect()
}

const CHUNKINGS: [&[usize]; 4] = [
    &[1, 2, 3, 5, 8, 13, 4064, 4100, 20, 3],
    &[4096, 4096, 27],
    &[7, 4089, 1, 4095, 27],
    &[3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 8086],
];

fn whole(x: &[f64]) -> f64 {
    let mut s = BlockSum::default();
    s.add_squares(0, x.len(), |i| x[i]);
    s.value()
}

#[test]
fn squares_in_any_chunks_are_bit_identical_to_one_call() {
    for x in [terms(8219), scrambled(8219, 1)] {
        squares_in_chunks(&x);
    }
}

fn squares_in_chunks(x: &[f64]) {
    let reference = whole(x);
    for chunks in CHUNKINGS {
        assert_eq!(chunks.iter().sum::<usize>(), x.len());
        let mut s = BlockSum::default();
        let mut t = 0;
        for &len in chunks {
            s.add_squares(t, len, |i| x[t + i]);
            t += len;
        }
        assert_eq!(s.value().to_bits(), reference.to_bits(), "{chunks:?}");
    }
}

#[test]
fn second_differences_in_any_chunks_equal_the_squares_of_the_same_terms() {
    for decades in [17, 1] {
        second_differences_in_chunks(decades);
    }
}

fn second_differences_in_chunks(decades: u64) {
    let n = 8219;
    let a = scrambled(n, decades);
    let b: Vec<f64> = a.iter().map(|v| 0.25 * v).collect();
    let c: Vec<f64> = scrambled(n + 5, decades)[5..].to_vec();
    let d: Vec<f64> = (0..n).map(|i| a[i] - 2.0 * b[i] + c[i]).collect();
    let reference = whole(&d);
    for chunks in CHUNKINGS {
        let mut s = BlockSum::default();
        let mut t = 0;
        for &len in chunks {
            s.add_second_differences(t, &a[t..t + len], &b[t..t + len], &c[t..t + len]);
            t += len;
        }
        assert_eq!(s.value().to_bits(), reference.to_bits(), "{chunks:?}");
    }
    // And the total is the sum of squares to the compensated sum's accuracy.
    let exact: f64 = {
        let mut e = Neumaier::default();
        for v in &d {
            e.add(v * v);
        }
        e.value()
    };
    // Each block of 4096 terms is summed in 4 plain lanes (error ~1024 eps of the
    // block's sum of squares), the blocks then compensated.
    assert!((reference - exact).abs() <= 2048.0 * f64::EPSILON * exact);
}

#[test]
fn the_running_value_does_not_change_the_state() {
    let x = terms(5000);
    let mut s = BlockSum::default();
    s.add_squares(0, 2500, |i| x[i]);
    let mid = s.value();
    assert_eq!(mid.to_bits(), s.value().to_bits());
    s.add_squares(2500, 2500, |i| x[2500 + i]);
    assert_eq!(s.value().to_bits(), whole(&x).to_bits());
}
