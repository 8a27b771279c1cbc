//! The streaming parity monitor: a chi-square test of the whitened parity
//! vector (per sample or over a sliding window) for abrupt faults, isolation by
//! the generalized likelihood ratio over the sensors' parity directions, and a
//! bank of two-sided CUSUMs, one per sensor direction, for slow drifts.
//!
//! The caller whitens: `q = A z_out + c` with `A = L^-1 V` and `c = -A b`,
//! L the Cholesky factor of the parity covariance, so q ~ N(0, I) while every
//! sensor is healthy. A bias f on sensor j adds `f a_j` (a_j column j of A).
//! All state (the window, the CUSUMs, the sample count) lives in the monitor,
//! so a stream cut into chunks gives the same answer as one call.

use ndarray::{Array1, Array2, ArrayView2};

use crate::CoreError;

/// The fixed part of a monitor: the whitening map, the sensors' directions,
/// the thresholds.
#[derive(Debug, Clone)]
pub struct MonitorDesign {
    /// A, (d, N): whitened parity from outputs, d = N - 3.
    pub a: Array2<f64>,
    /// c, (d,): whitened parity offset, `-A b`.
    pub c: Array1<f64>,
    /// Samples per chi-square test (1: per sample).
    pub window: usize,
    /// Chi-square threshold for `window * d` degrees of freedom.
    pub threshold: f64,
    /// Per sensor: may the GLR name it (its direction is not parallel to
    /// another's and not zero)?
    pub isolable: Vec<bool>,
    /// Per sensor: CUSUM reference k (noise std of that direction); 0 or
    /// non-finite disables that sensor's CUSUM (undetectable sensor).
    pub cusum_k: Vec<f64>,
    /// Per sensor: CUSUM threshold h (noise std).
    pub cusum_h: Vec<f64>,
}

/// What the monitor says about one chunk, sample by sample.
#[derive(Debug, Clone, Default)]
pub struct MonitorOutput {
    /// Chi-square statistic (NaN where not tested).
    pub statistic: Vec<f64>,
    /// The chi-square test ran: the sample is finite and the window is full.
    pub tested: Vec<bool>,
    /// The sample had no NaN or infinite output (others are skipped).
    pub valid: Vec<bool>,
    /// Chi-square alarm.
    pub abrupt: Vec<bool>,
    /// Largest CUSUM of the bank (noise std), NaN on an invalid sample.
    pub drift_statistic: Vec<f64>,
    /// A CUSUM crossed its threshold at this sample (it then restarts).
    pub drift: Vec<bool>,
    /// Sensor named: by the GLR at an abrupt alarm, else by the CUSUM that
    /// crossed; -1 for none or for a fault that cannot be isolated.
    pub isolated: Vec<i64>,
    /// Estimated fault size on the isolated sensor (output units; NaN when
    /// none), from the window mean.
    pub fault_size: Vec<f64>,
}

/// A running monitor over a stream of (K, N) output chunks.
#[derive(Debug, Clone)]
pub struct ParityMonitor {
    design: MonitorDesign,
    n: usize,
    d: usize,
    /// Column j of A as a unit vector (d values per sensor, zero if |a_j| = 0).
    unit: Vec<f64>,
    /// |a_j|.
    norm: Vec<f64>,
    /// A row-major, and c, as plain slices for the inner loop.
    a_rows: Vec<f64>,
    c_vec: Vec<f64>,
    ring: Vec<f64>,
    ring_sq: Vec<f64>,
    pos: usize,
    filled: usize,
    sum_q: Vec<f64>,
    sum_sq: f64,
    since_refresh: usize,
    g_up: Vec<f64>,
    g_down: Vec<f64>,
    samples: u64,
}

impl ParityMonitor {
    /// A monitor with empty state.
    pub fn new(design: MonitorDesign) -> Result<Self, CoreError> {
        let (d, n) = design.a.dim();
        if d == 0 || n <= 3 {
            return Err(CoreError::Shape(format!(
                "the whitened parity map must be (N - 3, N) with N > 3; got ({d}, {n})"
            )));
        }
        if design.c.len() != d
            || design.isolable.len() != n
            || design.cusum_k.len() != n
            || design.cusum_h.len() != n
        {
            return Err(CoreError::Shape(format!(
                "monitor design mismatch: A is ({d}, {n}), c has {}, isolable {}, cusum_k {}, \
                 cusum_h {}",
                design.c.len(),
                design.isolable.len(),
                design.cusum_k.len(),
                design.cusum_h.len()
            )));
        }
        if design
            .a
            .iter()
            .chain(design.c.iter())
            .any(|x| !x.is_finite())
        {
            return Err(CoreError::Parameter(
                "the whitened parity map must be finite".to_string(),
            ));
        }
        if design.window == 0 {
            return Err(CoreError::Parameter(
                "window must be >= 1 sample".to_string(),
            ));
        }
        if !(design.threshold.is_finite() && design.threshold > 0.0) {
            return Err(CoreError::Parameter(format!(
                "the chi-square threshold must be > 0; got {}",
                design.threshold
            )));
        }
        if design.cusum_h.iter().any(|&h| h.is_nan() || h <= 0.0) {
            return Err(CoreError::Parameter(
                "every CUSUM threshold must be > 0 (inf disables one)".to_string(),
            ));
        }
        let mut unit = vec![0.0; n * d];
        let mut norm = vec![0.0; n];
        for j in 0..n {
            let col = design.a.column(j);
            let s = col.iter().map(|x| x * x).sum::<f64>().sqrt();
            norm[j] = s;
            if s > 0.0 {
                for (r, x) in col.iter().enumerate() {
                    unit[j * d + r] = x / s;
                }
            }
        }
        let w = design.window;
        let a_rows: Vec<f64> = design.a.iter().copied().collect();
        let c_vec: Vec<f64> = design.c.to_vec();
        Ok(Self {
            design,
            a_rows,
            c_vec,
            n,
            d,
            unit,
            norm,
            ring: vec![0.0; w * d],
            ring_sq: vec![0.0; w],
            pos: 0,
            filled: 0,
            sum_q: vec![0.0; d],
            sum_sq: 0.0,
            since_refresh: 0,
            g_up: vec![0.0; n],
            g_down: vec![0.0; n],
            samples: 0,
        })
    }

    /// Number of sensors N.
    pub fn n_sensors(&self) -> usize {
        self.n
    }

    /// Samples seen so far (valid or not).
    pub fn samples(&self) -> u64 {
        self.samples
    }

    /// The design this monitor runs.
    pub fn design(&self) -> &MonitorDesign {
        &self.design
    }

    /// Forget the stream: empty window, CUSUMs at zero, sample count zero.
    pub fn reset(&mut self) {
        self.ring.fill(0.0);
        self.ring_sq.fill(0.0);
        self.pos = 0;
        self.filled = 0;
        self.sum_q.fill(0.0);
        self.sum_sq = 0.0;
        self.since_refresh = 0;
        self.g_up.fill(0.0);
        self.g_down.fill(0.0);
        self.samples = 0;
    }

    /// Run the tests over a (K, N) chunk of outputs (any strides).
    pub fn update(&mut self, z: ArrayView2<'_, f64>) -> Result<MonitorOutput, CoreError> {
        let (k, n) = z.dim();
        if n != self.n {
            return Err(CoreError::Shape(format!(
                "the monitor watches {} sensors; the chunk has {n} columns",
                self.n
            )));
        }
        let mut out = MonitorOutput {
            statistic: vec![f64::NAN; k],
            tested: vec![false; k],
            valid: vec![false; k],
            abrupt: vec![false; k],
            drift_statistic: vec![f64::NAN; k],
            drift: vec![false; k],
            isolated: vec![-1; k],
            fault_size: vec![f64::NAN; k],
        };
        // The common cluster sizes run with their sizes known at compile time
        // (the loops unroll, no bounds checks); others take the general path.
        match (self.d, self.n) {
            (1, 4) => self.run_fixed::<1, 4>(z, &mut out),
            (2, 5) => self.run_fixed::<2, 5>(z, &mut out),
            (3, 6) => self.run_fixed::<3, 6>(z, &mut out),
            (4, 7) => self.run_fixed::<4, 7>(z, &mut out),
            (5, 8) => self.run_fixed::<5, 8>(z, &mut out),
            (6, 9) => self.run_fixed::<6, 9>(z, &mut out),
            _ => self.run_dynamic(z, &mut out),
        }
        Ok(out)
    }

    fn run_dynamic(&mut self, z: ArrayView2<'_, f64>, out: &mut MonitorOutput) {
        let (k, n) = z.dim();
        let mut q = vec![0.0; self.d];
        let mut buf = vec![0.0; n];
        let contiguous = z.as_slice();
        for i in 0..k {
            self.samples += 1;
            // C-ordered chunks are read in place; any other layout one row at a time.
            let row: &[f64] = match contiguous {
                Some(all) => &all[i * n..(i + 1) * n],
                None => {
                    for (b, x) in buf.iter_mut().zip(z.row(i)) {
                        *b = *x;
                    }
                    &buf
                }
            };
            if !self.whiten(row, &mut q) {
                continue;
            }
            self.chi_square(i, &q, out);
            let (gmax, crossed) = self.cusum(&q);
            self.record_drift(i, gmax, crossed, out);
        }
    }

    fn run_fixed<const D: usize, const N: usize>(
        &mut self,
        z: ArrayView2<'_, f64>,
        out: &mut MonitorOutput,
    ) {
        let k = z.nrows();
        let mut a = [[0.0; N]; D];
        for (r, row) in a.iter_mut().enumerate() {
            row.copy_from_slice(&self.a_rows[r * N..(r + 1) * N]);
        }
        let mut c = [0.0; D];
        c.copy_from_slice(&self.c_vec);
        // A sensor without a CUSUM gets a zero direction and an infinite
        // threshold: its CUSUM stays at 0 and never alarms.
        let mut u = [[0.0; D]; N];
        let mut ref_k = [0.0; N];
        let mut h = [f64::INFINITY; N];
        for j in 0..N {
            if self.cusum_active(j) {
                u[j].copy_from_slice(&self.unit[j * D..(j + 1) * D]);
                ref_k[j] = self.design.cusum_k[j];
                h[j] = self.design.cusum_h[j];
            }
        }
        let mut g_up = [0.0; N];
        let mut g_down = [0.0; N];
        g_up.copy_from_slice(&self.g_up);
        g_down.copy_from_slice(&self.g_down);
        let contiguous = z.as_slice();
        for i in 0..k {
            self.samples += 1;
            let mut row = [0.0; N];
            match contiguous {
                Some(all) => row.copy_from_slice(&all[i * N..(i + 1) * N]),
                None => {
                    for (b, x) in row.iter_mut().zip(z.row(i)) {
                        *b = *x;
                    }
                }
            }
            if !row.iter().all(|x| x.is_finite()) {
                continue;
            }
            let mut q = c;
            for r in 0..D {
                for j in 0..N {
                    q[r] += a[r][j] * row[j];
                }
            }
            self.chi_square(i, &q, out);
            let mut gmax = 0.0_f64;
            let mut crossed: Option<(usize, f64)> = None;
            for j in 0..N {
                let mut s = 0.0;
                for r in 0..D {
                    s += u[j][r] * q[r];
                }
                let up = (g_up[j] + s - ref_k[j]).max(0.0);
                let down = (g_down[j] - s - ref_k[j]).max(0.0);
                g_up[j] = up;
                g_down[j] = down;
                let g = up.max(down);
                gmax = gmax.max(g);
                if g > h[j] && crossed.is_none_or(|(_, best)| g > best) {
                    crossed = Some((j, g));
                }
            }
            if crossed.is_some() {
                g_up = [0.0; N];
                g_down = [0.0; N];
            }
            self.record_drift(i, gmax, crossed.map(|(j, _)| j), out);
        }
        self.g_up.copy_from_slice(&g_up);
        self.g_down.copy_from_slice(&g_down);
    }

    /// Window the whitened sample and run the chi-square test (and the GLR at an alarm).
    fn chi_square(&mut self, i: usize, q: &[f64], out: &mut MonitorOutput) {
        out.valid[i] = true;
        self.push(q);
        if self.filled == self.design.window {
            let stat = self.sum_sq;
            out.statistic[i] = stat;
            out.tested[i] = true;
            if stat > self.design.threshold {
                out.abrupt[i] = true;
                let (j, size) = self.isolate();
                out.isolated[i] = j;
                out.fault_size[i] = size;
            }
        }
    }

    fn record_drift(&self, i: usize, gmax: f64, crossed: Option<usize>, out: &mut MonitorOutput) {
        out.drift_statistic[i] = gmax;
        if let Some(j) = crossed {
            out.drift[i] = true;
            if out.isolated[i] < 0 && self.design.isolable[j] {
                out.isolated[i] = j as i64;
                out.fault_size[i] = self.size_along(j);
            }
        }
    }

    fn cusum_active(&self, j: usize) -> bool {
        let (k, h) = (self.design.cusum_k[j], self.design.cusum_h[j]);
        k.is_finite() && k > 0.0 && h.is_finite() && self.norm[j] > 0.0
    }

    /// q = A z + c; false (q untouched in meaning) when z has a non-finite value.
    fn whiten(&self, z: &[f64], q: &mut [f64]) -> bool {
        if z.iter().any(|x| !x.is_finite()) {
            return false;
        }
        for ((qr, arow), c) in q
            .iter_mut()
            .zip(self.a_rows.chunks_exact(self.n))
            .zip(&self.c_vec)
        {
            let mut acc = *c;
            for (a, zj) in arow.iter().zip(z) {
                acc += a * zj;
            }
            *qr = acc;
        }
        true
    }

    /// Put q in the window (dropping the oldest when full).
    fn push(&mut self, q: &[f64]) {
        let (d, w) = (self.d, self.design.window);
        let sq: f64 = q.iter().map(|x| x * x).sum();
        if w == 1 {
            self.sum_q.copy_from_slice(q);
            self.sum_sq = sq;
            self.filled = 1;
            return;
        }
        let slot = &mut self.ring[self.pos * d..(self.pos + 1) * d];
        if self.filled == w {
            for (s, old) in self.sum_q.iter_mut().zip(slot.iter()) {
                *s -= old;
            }
            self.sum_sq -= self.ring_sq[self.pos];
        } else {
            self.filled += 1;
        }
        slot.copy_from_slice(q);
        for (s, new) in self.sum_q.iter_mut().zip(q) {
            *s += new;
        }
        self.ring_sq[self.pos] = sq;
        self.sum_sq += sq;
        self.pos = (self.pos + 1) % w;
        // Running sums lose a little to rounding at each subtraction: sum the
        // window afresh once per window length, O(d) per sample on average.
        self.since_refresh += 1;
        if self.since_refresh >= w {
            self.since_refresh = 0;
            self.sum_q.fill(0.0);
            for chunk in self.ring[..self.filled * d].chunks_exact(d) {
                for (s, x) in self.sum_q.iter_mut().zip(chunk) {
                    *s += x;
                }
            }
            self.sum_sq = self.ring_sq[..self.filled].iter().sum();
        }
    }

    /// GLR over the sensors: the sensor whose direction explains most of the
    /// window's summed parity, and its estimated fault size. -1 when the best
    /// explanation is a sensor that cannot be told from another.
    fn isolate(&self) -> (i64, f64) {
        let mut best = (usize::MAX, -1.0);
        for j in 0..self.n {
            if self.norm[j] == 0.0 {
                continue;
            }
            let proj = self.project(j);
            let glr = proj * proj;
            if glr > best.1 {
                best = (j, glr);
            }
        }
        let j = best.0;
        if j == usize::MAX || !self.design.isolable[j] {
            return (-1, f64::NAN);
        }
        (j as i64, self.size_along(j))
    }

    fn project(&self, j: usize) -> f64 {
        let u = &self.unit[j * self.d..(j + 1) * self.d];
        u.iter().zip(&self.sum_q).map(|(a, b)| a * b).sum()
    }

    /// Least-squares fault size on sensor j from the window mean of q.
    fn size_along(&self, j: usize) -> f64 {
        self.project(j) / (self.norm[j] * self.filled.max(1) as f64)
    }

    /// One step of the CUSUM bank on q; returns the largest CUSUM (before a
    /// restart) and the sensor whose CUSUM crossed, if any.
    fn cusum(&mut self, q: &[f64]) -> (f64, Option<usize>) {
        let d = self.d;
        let mut gmax = 0.0_f64;
        let mut crossed: Option<(usize, f64)> = None;
        for j in 0..self.n {
            if !self.cusum_active(j) {
                continue;
            }
            let (k, h) = (self.design.cusum_k[j], self.design.cusum_h[j]);
            let u = &self.unit[j * d..(j + 1) * d];
            let s: f64 = u.iter().zip(q).map(|(a, b)| a * b).sum();
            let up = (self.g_up[j] + s - k).max(0.0);
            let down = (self.g_down[j] - s - k).max(0.0);
            self.g_up[j] = up;
            self.g_down[j] = down;
            let g = up.max(down);
            gmax = gmax.max(g);
            if g > h && crossed.is_none_or(|(_, best)| g > best) {
                crossed = Some((j, g));
            }
        }
        if crossed.is_some() {
            // Restart the bank: the next alarm is a new detection.
            self.g_up.fill(0.0);
            self.g_down.fill(0.0);
        }
        (gmax, crossed.map(|(j, _)| j))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, s, Array2};

    /// A 4-sensor design with a chosen whitening (A rows orthonormal, A M = 0
    /// for M = [I; 1 1 1]/norm) is enough to check the bookkeeping.
    fn design(window: usize) -> MonitorDesign {
        // 5 sensors: x, y, z, (x+y)/sqrt2, (y+z)/sqrt2; A = left null rows.
        let r = 1.0 / 2.0_f64.sqrt();
        let m = array![
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 0.0, 1.0],
            [r, r, 0.0],
            [0.0, r, r]
        ];
        let v = crate::redundancy::parity_basis(m.view()).unwrap();
        MonitorDesign {
            c: Array1::zeros(2),
            a: v,
            window,
            // chi-square 1 - 1e-5 quantiles for 2 and 14 dof.
            threshold: if window == 1 { 23.03 } else { 48.72 },
            isolable: vec![true; 5],
            cusum_k: vec![0.5; 5],
            cusum_h: vec![8.0; 5],
        }
    }

    fn noise(k: usize, seed: u64) -> Array2<f64> {
        // A small deterministic generator (xorshift + Box-Muller).
        let mut s = seed.wrapping_mul(6364136223846793005).wrapping_add(1);
        let mut next = || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            ((s >> 11) as f64 + 0.5) / (1u64 << 53) as f64
        };
        Array2::from_shape_fn((k, 5), |_| {
            let (u1, u2) = (next(), next());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        })
    }

    #[test]
    fn chunks_give_the_same_answer_as_one_call() {
        for w in [1, 7] {
            let mut z = noise(1000, 3);
            z.slice_mut(s![600.., 2]).mapv_inplace(|x| x + 15.0);
            z[[100, 1]] = f64::NAN;
            let mut one = ParityMonitor::new(design(w)).unwrap();
            let all = one.update(z.view()).unwrap();
            let mut two = ParityMonitor::new(design(w)).unwrap();
            let mut stat = Vec::new();
            let mut iso = Vec::new();
            for lo in (0..1000).step_by(137) {
                let hi = (lo + 137).min(1000);
                let part = two.update(z.slice(s![lo..hi, ..])).unwrap();
                stat.extend(part.statistic);
                iso.extend(part.isolated);
            }
            for (a, b) in all.statistic.iter().zip(&stat) {
                assert!((a.is_nan() && b.is_nan()) || (a - b).abs() < 1e-9);
            }
            assert_eq!(all.isolated, iso);
            assert!(!all.valid[100] && !all.abrupt[100]);
            // The jump on sensor 2 is found and named.
            let first = all.abrupt.iter().position(|&x| x).unwrap();
            assert!(first >= 600, "false alarm at {first}");
            assert_eq!(all.isolated[first], 2);
            // Once the window is all faulty, the size estimate has std
            // 1 / (|a_j| sqrt(w)): within 3 std of the truth (|a_2| = 0.52).
            assert!(all.abrupt[800] && all.isolated[800] == 2);
            assert!((all.fault_size[800] - 15.0).abs() < 6.0 / (w as f64).sqrt());
        }
    }

    #[test]
    fn window_statistic_is_the_sum_of_the_last_w() {
        let z = noise(50, 9);
        let mut m1 = ParityMonitor::new(design(1)).unwrap();
        let per = m1.update(z.view()).unwrap().statistic;
        let mut m5 = ParityMonitor::new(design(5)).unwrap();
        let win = m5.update(z.view()).unwrap();
        assert!(!win.tested[3] && win.tested[4]);
        for i in 4..50 {
            let want: f64 = per[i - 4..=i].iter().sum();
            assert!((win.statistic[i] - want).abs() < 1e-9 * want.max(1.0));
        }
    }

    #[test]
    fn fixed_sizes_match_the_general_path() {
        for w in [1, 4] {
            let mut z = noise(3000, 11);
            z.slice_mut(s![1500.., 1])
                .mapv_inplace(|x| x + 0.01 * x.abs() + 12.0);
            z[[10, 0]] = f64::NAN;
            let mut d = design(w);
            d.cusum_k[3] = 0.0; // one sensor without a CUSUM
            let mut fixed = ParityMonitor::new(d.clone()).unwrap();
            let a = fixed.update(z.view()).unwrap();
            let b_z = z.t().to_owned();
            let mut general = ParityMonitor::new(d).unwrap();
            let mut b = MonitorOutput {
                statistic: vec![f64::NAN; 3000],
                tested: vec![false; 3000],
                valid: vec![false; 3000],
                abrupt: vec![false; 3000],
                drift_statistic: vec![f64::NAN; 3000],
                drift: vec![false; 3000],
                isolated: vec![-1; 3000],
                fault_size: vec![f64::NAN; 3000],
            };
            // A Fortran-ordered view through the general path.
            general.run_dynamic(b_z.t(), &mut b);
            assert_eq!(a.abrupt, b.abrupt);
            assert_eq!(a.drift, b.drift);
            assert_eq!(a.isolated, b.isolated);
            assert_eq!(a.valid, b.valid);
            for (x, y) in a.drift_statistic.iter().zip(&b.drift_statistic) {
                assert!((x.is_nan() && y.is_nan()) || (x - y).abs() < 1e-9);
            }
            for (x, y) in a.statistic.iter().zip(&b.statistic) {
                assert!((x.is_nan() && y.is_nan()) || (x - y).abs() < 1e-9);
            }
            assert!(a.drift.iter().any(|&x| x) && a.abrupt.iter().any(|&x| x));
        }
    }

    #[test]
    fn wrong_width_is_refused() {
        let mut m = ParityMonitor::new(design(1)).unwrap();
        let e = m.update(Array2::zeros((3, 4)).view()).unwrap_err();
        assert!(e.to_string().contains("5 sensors"), "{e}");
    }
}
