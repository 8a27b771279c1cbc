//! Compensated summation, so that sums over 1e8 terms keep ~15 digits.

/// Neumaier's compensated sum: the rounding error of every addition is kept
/// apart and added back at the end.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Neumaier {
    sum: f64,
    comp: f64,
}

impl Neumaier {
    #[inline]
    pub(crate) fn add(&mut self, x: f64) {
        let t = self.sum + x;
        if self.sum.abs() >= x.abs() {
            self.comp += (self.sum - t) + x;
        } else {
            self.comp += (x - t) + self.sum;
        }
        self.sum = t;
    }

    #[inline]
    pub(crate) fn value(&self) -> f64 {
        self.sum + self.comp
    }
}

/// Samples per block of a [`BlockSum`]: a multiple of its lane count.
pub(crate) const BLOCK: usize = 4096;
const LANES: usize = 4;

/// Sum of squares indexed by absolute sample number `t`: term `t` goes to lane
/// `t % 4`, the lanes are folded into a compensated total at every multiple of
/// [`BLOCK`]. The order of additions depends only on `t`, so any chunking of the
/// same data gives bit-identical totals; blocks keep the plain-float error at
/// ~BLOCK/4 * eps.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct BlockSum {
    lanes: [f64; LANES],
    total: Neumaier,
}

impl BlockSum {
    /// Add `terms[i]^2` as term number `t0 + i`; `terms` is produced by `term(i)`.
    #[inline]
    pub(crate) fn add_squares(&mut self, t0: usize, len: usize, term: impl Fn(usize) -> f64) {
        let mut i = 0;
        while i < len {
            let t = t0 + i;
            let block_end = (t / BLOCK + 1) * BLOCK;
            let end = len.min(i + (block_end - t));
            // Head until t is a multiple of the lane count, then whole lane groups.
            while i < end && (t0 + i) % LANES != 0 {
                let d = term(i);
                self.lanes[(t0 + i) % LANES] += d * d;
                i += 1;
            }
            while i + LANES <= end {
                for (l, lane) in self.lanes.iter_mut().enumerate() {
                    let d = term(i + l);
                    *lane += d * d;
                }
                i += LANES;
            }
            while i < end {
                let d = term(i);
                self.lanes[(t0 + i) % LANES] += d * d;
                i += 1;
            }
            if (t0 + i) % BLOCK == 0 {
                self.flush();
            }
        }
    }

    /// Add `(a[i] - 2 b[i] + c[i])^2` as term number `t0 + i`: the same sums as
    /// [`add_squares`](Self::add_squares) with that term, written over slices so
    /// that the compiler can vectorise the lane groups.
    #[inline]
    pub(crate) fn add_second_differences(&mut self, t0: usize, a: &[f64], b: &[f64], c: &[f64]) {
        let len = a.len();
        assert!(b.len() == len && c.len() == len, "blocks of one length");
        let term = |i: usize| a[i] - 2.0 * b[i] + c[i];
        let mut i = 0;
        while i < len {
            let t = t0 + i;
            let block_end = (t / BLOCK + 1) * BLOCK;
            let end = len.min(i + (block_end - t));
            while i < end && (t0 + i) % LANES != 0 {
                let d = term(i);
                self.lanes[(t0 + i) % LANES] += d * d;
                i += 1;
            }
            let body_end = i + (end - i) / LANES * LANES;
            lane_groups(
                &mut self.lanes,
                &a[i..body_end],
                &b[i..body_end],
                &c[i..body_end],
            );
            i = body_end;
            while i < end {
                let d = term(i);
                self.lanes[(t0 + i) % LANES] += d * d;
                i += 1;
            }
            if (t0 + i) % BLOCK == 0 {
                self.flush();
            }
        }
    }

    fn flush(&mut self) {
        let s = (self.lanes[0] + self.lanes[1]) + (self.lanes[2] + self.lanes[3]);
        self.total.add(s);
        self.lanes = [0.0; LANES];
    }

    /// The total so far (pending lanes included), without changing the state.
    pub(crate) fn value(&self) -> f64 {
        let mut t = self.total;
        t.add((self.lanes[0] + self.lanes[1]) + (self.lanes[2] + self.lanes[3]));
        t.value()
    }
}

/// Lane-group body of [`BlockSum::add_second_differences`] (lengths multiples of 4).
#[inline(always)]
fn lane_groups_portable(lanes: &mut [f64; LANES], a: &[f64], b: &[f64], c: &[f64]) {
    let mut acc = *lanes;
    let groups = a
        .chunks_exact(LANES)
        .zip(b.chunks_exact(LANES))
        .zip(c.chunks_exact(LANES));
    for ((x, y), z) in groups {
        for l in 0..LANES {
            let d = x[l] - 2.0 * y[l] + z[l];
            acc[l] += d * d;
        }
    }
    *lanes = acc;
}

/// The same body compiled for AVX (4 lanes in one register). Only AVX, not FMA:
/// the operations and their order per lane are those of the portable body, so
/// results are bit-identical on every machine.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn lane_groups_avx(lanes: &mut [f64; LANES], a: &[f64], b: &[f64], c: &[f64]) {
    lane_groups_portable(lanes, a, b, c);
}

#[inline]
fn lane_groups(lanes: &mut [f64; LANES], a: &[f64], b: &[f64], c: &[f64]) {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx") {
            // SAFETY: AVX support was just detected.
            unsafe { lane_groups_avx(lanes, a, b, c) };
            return;
        }
    }
    lane_groups_portable(lanes, a, b, c);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn neumaier_keeps_small_terms() {
        let mut s = Neumaier::default();
        s.add(1e16);
        for _ in 0..1000 {
            s.add(1.0);
        }
        s.add(-1e16);
        assert_eq!(s.value(), 1000.0);
    }

    #[test]
    fn block_sum_does_not_depend_on_chunking() {
        let x: Vec<f64> = (0..20_000).map(|i| ((i as f64) * 0.37).sin()).collect();
        let mut whole = BlockSum::default();
        whole.add_squares(0, x.len(), |i| x[i]);
        let mut parts = BlockSum::default();
        let mut t = 0;
        for len in [1, 3, 4095, 5000, 7, 10_894] {
            parts.add_squares(t, len, |i| x[t + i]);
            t += len;
        }
        assert_eq!(t, x.len());
        assert_eq!(whole.value().to_bits(), parts.value().to_bits());
        let zeros = vec![0.0; x.len()];
        let mut sliced = BlockSum::default();
        sliced.add_second_differences(0, &x[..7], &zeros[..7], &zeros[..7]);
        sliced.add_second_differences(7, &x[7..], &zeros[7..], &zeros[7..]);
        assert_eq!(whole.value().to_bits(), sliced.value().to_bits());
        let exact: f64 = x.iter().map(|v| v * v).sum();
        assert!((whole.value() - exact).abs() < 1e-10 * exact);
    }
}

#[cfg(test)]
mod chunking_tests;
