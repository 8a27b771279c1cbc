//! Overlapping, modified and total Allan variance of rate samples, one-shot or
//! streamed.
//!
//! With `y_k` the rate samples (k = 0..n-1) and `S_0 = 0`, `S_{k+1} = S_k + y_k - c`
//! their cumulative sum (`c` an offset that the statistics do not depend on), the
//! N = n + 1 values `S` play the role of the phase of NIST SP 1065, in units of
//! "rate x samples". For an averaging factor m (tau = m / rate):
//!
//! ```text
//! overlapping  AVAR = sum_{j=0}^{N-2m-1} (S_{j+2m} - 2 S_{j+m} + S_j)^2 / (2 m^2 (N - 2m))
//! modified     MVAR = sum_{j=0}^{N-3m} v_j^2 / (2 m^4 (N - 3m + 1)),
//!              v_j = sum_{i=j}^{j+m-1} (S_{i+2m} - 2 S_{i+m} + S_i)
//! total        TOTVAR = sum_{i=1}^{N-2} (S*_{i-m} - 2 S_i + S*_{i+m})^2 / (2 m^2 (N - 2)),
//!              S* the series reflected at both ends: S*_{-j} = 2 S_0 - S_j,
//!              S*_{N-1+j} = 2 S_{N-1} - S_{N-1-j}
//! ```
//!
//! (SP 1065 eqs. 11, 14 and 25, written on rate data). Every term needs S at most
//! `span = 2 m_max` (3 m_max for modified) samples back, so the accumulator keeps
//! a ring of `span + STEP` cumulative values per axis and nothing else that grows.

use ndarray::{Array2, ArrayView2};

use super::compensated::{BlockSum, Neumaier};
use crate::CoreError;

#[cfg(test)]
mod tests;

/// Which member of the Allan family to compute.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Method {
    /// Fully overlapping Allan variance (SP 1065 eq. 11).
    Overlapping,
    /// Modified Allan variance (SP 1065 eq. 14).
    Modified,
    /// Total variance, the series reflected at both ends (SP 1065 eq. 25).
    Total,
}

impl Method {
    /// How many multiples of m back a term reaches.
    fn span_factor(self) -> usize {
        match self {
            Method::Overlapping | Method::Total => 2,
            Method::Modified => 3,
        }
    }
}

/// The largest averaging factor m that leaves at least two terms in the sum for
/// `n_samples` rate samples (0 when even m = 1 does not).
pub fn max_factor(n_samples: usize, method: Method) -> usize {
    let big_n = n_samples + 1;
    match method {
        // N - 2m >= 2
        Method::Overlapping | Method::Total => big_n.saturating_sub(2) / 2,
        // N - 3m + 1 >= 2
        Method::Modified => big_n.saturating_sub(1) / 3,
    }
}

/// Number of terms in the sum for `count` cumulative values (n + 1), factor m.
fn terms(method: Method, count: usize, m: usize) -> usize {
    match method {
        Method::Overlapping => count.saturating_sub(2 * m),
        Method::Modified => (count + 1).saturating_sub(3 * m),
        Method::Total => {
            if count > 2 * m {
                count - 2
            } else {
                0
            }
        }
    }
}

/// Allan-family variances of every axis at every averaging factor.
#[derive(Debug, Clone, PartialEq)]
pub struct AllanVariance {
    /// (factors, axes) variance in (input unit)^2; NaN where fewer than two terms.
    pub avar: Array2<f64>,
    /// Number of terms in each factor's sum (the `N - 2m` of the formula).
    pub n_terms: Vec<usize>,
    /// Rate samples consumed.
    pub samples: usize,
}

/// Samples whose mean becomes the offset `c` subtracted before summing: keeps the
/// cumulative sums small (a bias of 1e3 times the noise would otherwise cost digits).
const OFFSET_SAMPLES: usize = 1 << 16;
/// Samples processed per step; the ring holds `span + STEP` cumulative values.
const STEP: usize = 1 << 16;
/// Work (terms) per step below which threads are not worth starting.
const PARALLEL_WORK: usize = 1 << 19;

#[derive(Debug, Clone, Default)]
struct PairState {
    /// Sum of squares of the regular terms.
    sum: BlockSum,
    /// Total variance: the reflected terms at the start.
    edge: Neumaier,
    /// Modified variance: the running inner sum v_j.
    v: f64,
}

/// Streaming Allan-family variance: feed (rows, axes) chunks with
/// [`update`](Self::update), read [`result`](Self::result) at any time. Memory is
/// `(span_factor * m_max + 65536)` floats per axis whatever the length of the
/// recording; the values do not depend on how the data is chunked.
#[derive(Debug, Clone)]
pub struct AllanAccumulator {
    method: Method,
    ms: Vec<usize>,
    axes: usize,
    span: usize,
    cap: usize,
    /// Per axis, `cap` cumulative values; S_k lives in slot k % cap.
    rings: Vec<Vec<f64>>,
    /// Number of cumulative values S_0..S_{count-1} so far (0 before the offset is set).
    count: usize,
    running: Vec<Neumaier>,
    offset: Option<Vec<f64>>,
    /// Row-major samples waiting for the offset.
    pending: Vec<f64>,
    /// Per factor then axis.
    states: Vec<PairState>,
    samples: usize,
    threads: usize,
    /// When set, every new cumulative value is also appended here (row-major), for
    /// a caller that keeps them elsewhere (see [`second_difference_squares`]).
    emitted: Option<Vec<f64>>,
}

impl AllanAccumulator {
    /// An accumulator for `axes` channels at the averaging factors `ms`
    /// (strictly increasing, >= 1).
    pub fn new(ms: &[usize], axes: usize, method: Method) -> Result<Self, CoreError> {
        Self::with_samples(ms, axes, method, None)
    }

    /// As [`new`](Self::new); `exact_samples`, the number of samples that will be
    /// fed in all, trims the ring for short records.
    fn with_samples(
        ms: &[usize],
        axes: usize,
        method: Method,
        exact_samples: Option<usize>,
    ) -> Result<Self, CoreError> {
        if axes == 0 {
            return Err(CoreError::Shape(
                "x must have at least one axis (column)".into(),
            ));
        }
        if ms.is_empty() {
            return Err(CoreError::Parameter(
                "no averaging factors: give at least one tau".into(),
            ));
        }
        if ms[0] == 0 || ms.windows(2).any(|w| w[1] <= w[0]) {
            return Err(CoreError::Parameter(
                "averaging factors m must be >= 1 and strictly increasing".into(),
            ));
        }
        let m_max = *ms.last().expect("non-empty");
        let span = method.span_factor().checked_mul(m_max).ok_or_else(|| {
            CoreError::Parameter(format!("averaging factor {m_max} is too large"))
        })?;
        let mut cap = span + STEP + 1;
        if let Some(n) = exact_samples {
            cap = cap.min(n + 1).max(span + 1);
        }
        let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
        Ok(Self {
            method,
            ms: ms.to_vec(),
            axes,
            span,
            cap,
            rings: vec![vec![0.0; cap]; axes],
            count: 0,
            running: vec![Neumaier::default(); axes],
            offset: None,
            pending: Vec::new(),
            states: vec![PairState::default(); ms.len() * axes],
            samples: 0,
            threads,
            emitted: None,
        })
    }

    /// Start (or stop) keeping a copy of every new cumulative value S_k; see
    /// [`take_cumulative`](Self::take_cumulative). Call it before the first
    /// update to get them all.
    pub fn keep_cumulative(&mut self, keep: bool) {
        self.emitted = keep.then(Vec::new);
    }

    /// The cumulative values S_k (row-major, axes per row) added since the last
    /// call, S_0 = 0 first: with them a caller can compute the sums of factors
    /// too long for the ring from storage (e.g. a file), with the same S.
    pub fn take_cumulative(&mut self) -> Vec<f64> {
        self.emitted
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// Rate samples consumed so far.
    pub fn samples(&self) -> usize {
        self.samples
    }

    /// Feed the next `(rows, axes)` chunk of rate samples (any memory layout).
    /// NaN or infinite samples are refused, naming the sample and axis; the
    /// accumulator is left unchanged in that case.
    pub fn update(&mut self, chunk: ArrayView2<'_, f64>) -> Result<(), CoreError> {
        if chunk.ncols() != self.axes {
            return Err(CoreError::Shape(format!(
                "chunk must be (rows, {}) like the first one; got ({}, {})",
                self.axes,
                chunk.nrows(),
                chunk.ncols()
            )));
        }
        let all_finite = chunk.iter().all(|v| v.is_finite());
        if let Some(((r, a), v)) = (!all_finite)
            .then(|| chunk.indexed_iter().find(|(_, v)| !v.is_finite()))
            .flatten()
        {
            return Err(CoreError::Parameter(format!(
                "sample {} of axis {a} is {v}: fill or cut NaN gaps before computing the Allan deviation",
                self.samples + r
            )));
        }
        self.samples += chunk.nrows();
        let mut rows = chunk.rows().into_iter();
        if self.offset.is_none() {
            for row in rows.by_ref() {
                self.pending.extend(row.iter());
                if self.pending.len() >= OFFSET_SAMPLES * self.axes {
                    break;
                }
            }
            if self.pending.len() < OFFSET_SAMPLES * self.axes {
                return Ok(());
            }
            self.start();
        }
        // The remaining rows, STEP at a time, into a row-major buffer.
        let mut buf: Vec<f64> = Vec::with_capacity(STEP.min(chunk.nrows()) * self.axes);
        for row in rows {
            buf.extend(row.iter());
            if buf.len() == STEP * self.axes {
                self.push(&buf);
                buf.clear();
            }
        }
        if !buf.is_empty() {
            self.push(&buf);
        }
        Ok(())
    }

    /// Fix the offset from the pending samples, store S_0 and process them.
    fn start(&mut self) {
        let rows = self.pending.len() / self.axes;
        let mut offset = vec![0.0; self.axes];
        for (a, o) in offset.iter_mut().enumerate() {
            let mut s = Neumaier::default();
            for r in 0..rows {
                s.add(self.pending[r * self.axes + a]);
            }
            *o = if rows > 0 {
                s.value() / rows as f64
            } else {
                0.0
            };
        }
        self.offset = Some(offset);
        for ring in &mut self.rings {
            ring[0] = 0.0;
        }
        if let Some(e) = self.emitted.as_mut() {
            e.extend(std::iter::repeat_n(0.0, self.axes));
        }
        self.count = 1;
        let pending = std::mem::take(&mut self.pending);
        for step in pending.chunks(STEP * self.axes) {
            self.push(step);
        }
    }

    /// Append row-major samples (at most STEP rows) and process the new terms.
    fn push(&mut self, rows_major: &[f64]) {
        let len = rows_major.len() / self.axes;
        let k0 = self.count;
        let k1 = k0 + len;
        let offset = self.offset.as_ref().expect("started");
        for a in 0..self.axes {
            let ring = &mut self.rings[a];
            let run = &mut self.running[a];
            let c = offset[a];
            let mut slot = k0 % self.cap;
            for r in 0..len {
                run.add(rows_major[r * self.axes + a] - c);
                ring[slot] = run.value();
                slot += 1;
                if slot == self.cap {
                    slot = 0;
                }
            }
        }
        self.count = k1;
        if let Some(e) = self.emitted.as_mut() {
            for r in 0..len {
                for ring in &self.rings {
                    e.push(ring[(k0 + r) % self.cap]);
                }
            }
        }

        let work = len * self.states.len();
        let threads = if work >= PARALLEL_WORK {
            self.threads.min(self.states.len())
        } else {
            1
        };
        let ctx = StepContext {
            method: self.method,
            ms: &self.ms,
            axes: self.axes,
            cap: self.cap,
            rings: &self.rings,
            k0,
            k1,
        };
        if threads <= 1 {
            ctx.process(self.states.iter_mut().enumerate());
        } else {
            // Pair i goes to thread i % threads: short taus (their lagged values
            // still in cache) and long ones (fetched from memory) spread evenly.
            let mut parts: Vec<Vec<(usize, &mut PairState)>> =
                (0..threads).map(|_| Vec::new()).collect();
            for (i, st) in self.states.iter_mut().enumerate() {
                parts[i % threads].push((i, st));
            }
            std::thread::scope(|scope| {
                for part in parts {
                    let ctx = &ctx;
                    scope.spawn(move || ctx.process(part.into_iter()));
                }
            });
        }
        debug_assert!(self.span < self.cap);
    }

    /// The variances so far. Fewer than 65536 samples seen: the offset is fixed
    /// now from what has been seen.
    pub fn result(&mut self) -> AllanVariance {
        if self.offset.is_none() {
            self.start();
        }
        let count = self.count;
        let mut avar = Array2::<f64>::from_elem((self.ms.len(), self.axes), f64::NAN);
        let mut n_terms = Vec::with_capacity(self.ms.len());
        for (mi, &m) in self.ms.iter().enumerate() {
            let l = terms(self.method, count, m);
            n_terms.push(l);
            if l < 2 {
                continue;
            }
            let mf = m as f64;
            for a in 0..self.axes {
                let st = &self.states[mi * self.axes + a];
                avar[[mi, a]] = match self.method {
                    Method::Overlapping => st.sum.value() / (2.0 * mf * mf * l as f64),
                    Method::Modified => st.sum.value() / (2.0 * mf * mf * mf * mf * l as f64),
                    Method::Total => {
                        let right = self.right_edge(a, m);
                        let mut t = st.edge;
                        t.add(right);
                        t.add(st.sum.value());
                        t.value() / (2.0 * mf * mf * l as f64)
                    }
                };
            }
        }
        AllanVariance {
            avar,
            n_terms,
            samples: self.samples,
        }
    }

    /// Total variance: sum of the reflected terms at the end, i in [N-m, N-2].
    fn right_edge(&self, a: usize, m: usize) -> f64 {
        let ring = &self.rings[a];
        let s = |k: usize| ring[k % self.cap];
        let n = self.count;
        let last = s(n - 1);
        let mut total = Neumaier::default();
        for i in (n - m)..(n - 1) {
            let d = s(i - m) - 2.0 * s(i) + 2.0 * last - s(2 * n - 2 - i - m);
            total.add(d * d);
        }
        total.value()
    }
}

/// What one step's term processing reads (shared by the threads).
struct StepContext<'a> {
    method: Method,
    ms: &'a [usize],
    axes: usize,
    cap: usize,
    rings: &'a [Vec<f64>],
    k0: usize,
    k1: usize,
}

impl StepContext<'_> {
    /// Process the terms of the new cumulative values [k0, k1) for the given
    /// (pair number, state) items; pairs are numbered factor-major.
    fn process<'s>(&self, states: impl Iterator<Item = (usize, &'s mut PairState)>) {
        let mut scratch = Vec::new();
        for (idx, st) in states {
            let m = self.ms[idx / self.axes];
            let ring = &self.rings[idx % self.axes];
            match self.method {
                Method::Overlapping => self.overlapping(ring, m, st),
                Method::Total => {
                    self.overlapping(ring, m, st);
                    self.left_edge(ring, m, st);
                }
                Method::Modified => self.modified(ring, m, st, &mut scratch),
            }
        }
    }

    /// Regular terms: newest index t in [max(k0, 2m), k1).
    fn overlapping(&self, ring: &[f64], m: usize, st: &mut PairState) {
        let t0 = self.k0.max(2 * m);
        for_segments(
            self.cap,
            t0,
            self.k1,
            [0, m, 2 * m],
            |t, len, [s0, s1, s2]| {
                let (a, b, c) = (
                    &ring[s0..s0 + len],
                    &ring[s1..s1 + len],
                    &ring[s2..s2 + len],
                );
                st.sum.add_second_differences(t, a, b, c);
            },
        );
    }

    /// Total variance, reflected terms at the start: centre i in [1, m-1], newest
    /// index t = i + m, term -S_{m-i} - 2 S_i + S_{i+m} (S_0 = 0).
    fn left_edge(&self, ring: &[f64], m: usize, st: &mut PairState) {
        let s = |k: usize| ring[k % self.cap];
        for t in self.k0.max(m + 1)..self.k1.min(2 * m) {
            let i = t - m;
            let d = -s(m - i) - 2.0 * s(i) + s(t);
            st.edge.add(d * d);
        }
    }

    /// Modified: v_j for newest index t = j + 3m - 1, by the recursion
    /// v_j = v_{j-1} + S_t - 3 S_{t-m} + 3 S_{t-2m} - S_{t-3m}, recomputed directly
    /// every max(4096, 8m) terms so that rounding cannot accumulate.
    fn modified(&self, ring: &[f64], m: usize, st: &mut PairState, scratch: &mut Vec<f64>) {
        let t0 = self.k0.max(3 * m - 1);
        if t0 >= self.k1 {
            return;
        }
        let resync = (8 * m).max(4096);
        let s = |k: usize| ring[k % self.cap];
        scratch.clear();
        let mut v = st.v;
        for t in t0..self.k1 {
            let j = t + 1 - 3 * m;
            if j % resync == 0 {
                let mut w = Neumaier::default();
                for_segments(
                    self.cap,
                    j + 2 * m,
                    j + 3 * m,
                    [0, m, 2 * m],
                    |_, len, [a, b, c]| {
                        for i in 0..len {
                            w.add(ring[a + i] - 2.0 * ring[b + i] + ring[c + i]);
                        }
                    },
                );
                v = w.value();
            } else {
                v += (s(t) - s(t - 3 * m)) - 3.0 * (s(t - m) - s(t - 2 * m));
            }
            scratch.push(v);
        }
        st.v = v;
        st.sum.add_squares(t0, scratch.len(), |i| scratch[i]);
    }
}

/// Split newest indices [t0, t1) into runs where every lagged index t - lag sits
/// in a contiguous stretch of the ring; `f(t, len, slots)` gets each run's first
/// index, length and the ring slot of each lag at that first index.
fn for_segments<const K: usize>(
    cap: usize,
    t0: usize,
    t1: usize,
    lags: [usize; K],
    mut f: impl FnMut(usize, usize, [usize; K]),
) {
    let mut t = t0;
    while t < t1 {
        let slots = lags.map(|l| (t - l) % cap);
        let len = slots.iter().fold(t1 - t, |len, &s| len.min(cap - s));
        f(t, len, slots);
        t += len;
    }
}

/// Per column, the sum of `(a - 2 b + c)^2` over the rows of three (rows, axes)
/// blocks: the overlapping terms `S_t - 2 S_{t-m} + S_{t-2m}` (or the reflected
/// ones of the total variance) computed from cumulative values kept outside the
/// ring. Blocked and compensated like the ring's sums.
pub fn second_difference_squares(
    a: ArrayView2<'_, f64>,
    b: ArrayView2<'_, f64>,
    c: ArrayView2<'_, f64>,
) -> Result<Vec<f64>, CoreError> {
    same_shape(&a, &b, &c)?;
    let mut out = Vec::with_capacity(a.ncols());
    for j in 0..a.ncols() {
        let (ca, cb, cc) = (a.column(j), b.column(j), c.column(j));
        let mut sum = BlockSum::default();
        match (ca.as_slice(), cb.as_slice(), cc.as_slice()) {
            (Some(x), Some(y), Some(z)) => sum.add_second_differences(0, x, y, z),
            _ => sum.add_squares(0, a.nrows(), |i| ca[i] - 2.0 * cb[i] + cc[i]),
        }
        out.push(sum.value());
    }
    Ok(out)
}

/// Per column, the compensated sum of `a - 2 b + c` over the rows of three
/// (rows, axes) blocks: a piece of the modified variance's inner sum
/// `v_j = sum_{i=j}^{j+m-1} (S_{i+2m} - 2 S_{i+m} + S_i)` from stored cumulative values.
pub fn second_difference_sums(
    a: ArrayView2<'_, f64>,
    b: ArrayView2<'_, f64>,
    c: ArrayView2<'_, f64>,
) -> Result<Vec<f64>, CoreError> {
    same_shape(&a, &b, &c)?;
    Ok((0..a.ncols())
        .map(|j| {
            let mut w = Neumaier::default();
            for ((x, y), z) in a.column(j).iter().zip(b.column(j)).zip(c.column(j)) {
                w.add(x - 2.0 * y + z);
            }
            w.value()
        })
        .collect())
}

/// The modified variance's recursion on stored cumulative values: for each row
/// k of four (rows, axes) blocks `S_t, S_{t-m}, S_{t-2m}, S_{t-3m}` (t the newest
/// index of term j), `v += (S_t - S_{t-3m}) - 3 (S_{t-m} - S_{t-2m})`, as the ring
/// does between recomputations. `v` (axes,) is the state before the first row
/// and is updated; returns per column the sum of the squared `v`.
pub fn modified_recursion(
    s0: ArrayView2<'_, f64>,
    s1: ArrayView2<'_, f64>,
    s2: ArrayView2<'_, f64>,
    s3: ArrayView2<'_, f64>,
    v: &mut [f64],
) -> Result<Vec<f64>, CoreError> {
    same_shape(&s0, &s1, &s2)?;
    same_shape(&s0, &s1, &s3)?;
    if v.len() != s0.ncols() {
        return Err(CoreError::Shape(format!(
            "v must have one value per column ({}); got {}",
            s0.ncols(),
            v.len()
        )));
    }
    let mut out = Vec::with_capacity(v.len());
    for (j, vj) in v.iter_mut().enumerate() {
        let (c0, c1, c2, c3) = (s0.column(j), s1.column(j), s2.column(j), s3.column(j));
        let mut sum = BlockSum::default();
        let mut values = Vec::with_capacity(s0.nrows());
        for k in 0..s0.nrows() {
            *vj += (c0[k] - c3[k]) - 3.0 * (c1[k] - c2[k]);
            values.push(*vj);
        }
        sum.add_squares(0, values.len(), |i| values[i]);
        out.push(sum.value());
    }
    Ok(out)
}

fn same_shape(
    a: &ArrayView2<'_, f64>,
    b: &ArrayView2<'_, f64>,
    c: &ArrayView2<'_, f64>,
) -> Result<(), CoreError> {
    if a.dim() != b.dim() || a.dim() != c.dim() {
        return Err(CoreError::Shape(format!(
            "the blocks must have one shape; got {:?}, {:?}, {:?}",
            a.dim(),
            b.dim(),
            c.dim()
        )));
    }
    Ok(())
}

/// One-shot Allan-family variance of `x` (n, axes) at the averaging factors `ms`
/// (strictly increasing, each leaving at least two terms: see [`max_factor`]).
pub fn allan_variance(
    x: ArrayView2<'_, f64>,
    ms: &[usize],
    method: Method,
) -> Result<AllanVariance, CoreError> {
    let n = x.nrows();
    let limit = max_factor(n, method);
    if let Some(&m) = ms.iter().find(|&&m| m > limit) {
        let need = match method {
            Method::Overlapping | Method::Total => 2 * m + 1,
            Method::Modified => 3 * m,
        };
        return Err(CoreError::Parameter(format!(
            "averaging factor m = {m} needs at least {need} samples; x has {n}"
        )));
    }
    let mut acc = AllanAccumulator::with_samples(ms, x.ncols(), method, Some(n))?;
    acc.update(x)?;
    Ok(acc.result())
}
