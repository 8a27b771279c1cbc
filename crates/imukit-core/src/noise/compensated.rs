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
        let exact: f64 = x.iter().map(|v| v * v).sum();
        assert!((whole.value() - exact).abs() < 1e-10 * exact);
    }
}
