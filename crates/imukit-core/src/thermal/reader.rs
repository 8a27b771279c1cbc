//! The temperature a sample is compensated at: the thermometer reading put in
//! the model's unit, the die temperature of a sensor that lags its
//! thermometer (first-order response, carried from one chunk to the next)
//! and the clamped offset `T - T_0` with its range flag. Both compensation
//! passes read their temperatures here a block at a time ([`super::chain`]
//! for N > 3, [`super::block`] for N = 3), and [`super::lag_filter`] its die
//! temperatures, in the same runs: one algorithm, the same bits.

use super::Range;
use crate::CoreError;

/// The last sample of a lagged stream: what the next chunk continues from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LagState {
    /// Time stamp, s.
    pub t: f64,
    /// Thermometer reading, in the model's unit.
    pub temperature: f64,
    /// Die temperature, in the model's unit.
    pub die: f64,
}

/// A first-order thermal lag: time constant `tau` (s, > 0) and where the
/// previous chunk ended (None: start at the first reading).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lag {
    /// Time constant, s.
    pub tau: f64,
    /// The previous chunk's last sample.
    pub state: Option<LagState>,
}

/// Reading -> die temperature -> clamped offset, a block at a time.
pub(super) struct Reader<'a> {
    temps: &'a [f64],
    times: &'a [f64],
    offset: f64,
    range: Range,
    lag: Option<(f64, Option<LagState>)>,
    decay: Decay,
}

/// `exp(-h / tau)` for the spacing `h` of two samples, a function of `h`
/// alone (so a stream gives the same numbers however it is cut in chunks)
/// that takes one `exp` per change of `h`'s leading 26 mantissa bits: time
/// stamps with a constant rate still differ in their last bits from one
/// spacing to the next, which cost an `exp` per sample. With `h_0` the
/// spacing cut to those bits, `exp(-h / tau) = exp(-h_0 / tau) exp(-e)`,
/// `e = (h - h_0) / tau` (`h - h_0` exact, `|e| < 2^-26 h / tau`), and
/// `exp(-e)` by its series to `e^3`, whose remainder `e^4 / 24` is far
/// below the rounding of the result.
#[derive(Debug, Clone, Copy)]
struct Decay {
    tau: f64,
    inv_tau: f64,
    /// Bits of the last `h_0`, and `exp(-h_0 / tau)`.
    key: u64,
    base: f64,
}

impl Decay {
    const LOW: u64 = (1 << 26) - 1;

    fn new(tau: f64) -> Self {
        Self {
            tau,
            inv_tau: 1.0 / tau,
            key: f64::NAN.to_bits(),
            base: f64::NAN,
        }
    }

    /// `h_0`: `h` cut to its leading 26 mantissa bits.
    #[inline(always)]
    fn cut(h: f64) -> f64 {
        f64::from_bits(h.to_bits() & !Self::LOW)
    }

    /// `exp(-h_0 / tau)`, computed again only when `h_0` changes.
    #[inline(always)]
    fn base(&mut self, h0: f64) -> f64 {
        if h0.to_bits() != self.key {
            self.base = (-h0 / self.tau).exp();
            self.key = h0.to_bits();
        }
        self.base
    }

    /// `exp(-h / tau)` from `base = exp(-h_0 / tau)`.
    #[inline(always)]
    fn series(base: f64, h: f64, h0: f64, inv_tau: f64) -> f64 {
        let e = (h - h0) * inv_tau;
        base * (1.0 - e * (1.0 - 0.5 * e * (1.0 - e * (1.0 / 3.0))))
    }
}

/// Samples per run of the lagged reading's passes (its buffers on the stack).
pub(super) const RUN: usize = 128;

#[cold]
fn not_finite(s: usize, v: f64) -> CoreError {
    CoreError::Parameter(format!("temperature must be finite; sample {s} is {v}"))
}

#[cold]
fn backwards(s: usize, h: f64) -> CoreError {
    CoreError::Parameter(format!(
        "time must be finite and non-decreasing; sample {s} is {h} s after the previous one"
    ))
}

/// The constant `c` of one step of the lag, `y = d y_prev + c`: the exact
/// response of the die temperature to a reading that ramps from `before` to
/// `now` over `h` s, with `d = exp(-h / tau)` (`slope tau` cancels in `y`
/// when the slope is steep; the form is kept as it is for the bits).
#[inline(always)]
fn step(before: f64, now: f64, h: f64, tau: f64, d: f64) -> f64 {
    let slope = if h > 0.0 { (now - before) / h } else { 0.0 };
    let st = slope * tau;
    (now - st) + d * (st - before)
}

/// The die temperature `h` s after `prev`, the reading now `temp` (decay
/// `exp(-h / tau)`): one [`step`], for filters that run sample by sample
/// ([`super::dynamics`]).
#[inline(always)]
pub(super) fn ramp(temp: f64, h: f64, tau: f64, decay: f64, prev: LagState) -> f64 {
    decay * prev.die + step(prev.temperature, temp, h, tau, decay)
}

/// Steps [`scan`] composes into one: the lanes of its last recurrence.
const WIDTH: usize = 8;

/// The steps `(d, c)` of a run with [`WIDTH`] identity steps `(1, 0)` in
/// front: `[WIDTH + l]` is the run's sample l.
type Steps = ([f64; WIDTH + RUN], [f64; WIDTH + RUN]);

/// Each step composed with the one `s` before it (`y = d y_prev + c` twice
/// is `y = (d d') y_pp + (d c' + c)`): from covering `s` samples back to
/// covering `2 s`.
#[inline(always)]
fn compose(from: &Steps, to: &mut Steps, s: usize) {
    for k in WIDTH..WIDTH + RUN {
        to.1[k] = from.0[k] * from.1[k - s] + from.1[k];
        to.0[k] = from.0[k] * from.0[k - s];
    }
}

/// The linear recurrence `y_k = d_k y_(k-1) + c_k` over a run (`y_(-1) =
/// y0`, the steps in `a`, which it overwrites) into `y`.
///
/// Sample by sample it is a chain of a multiply and an add from one sample
/// to the next (their latencies, 5 to 6 cycles a sample, bound it). Here each step is first composed with
/// the steps before it, doubling the span three times (1, 2, 4 back:
/// vectorised over the samples) into `y_k = D_k y_(k-8) + C_k` (`D_k` the
/// product of the last 8 decays, `C_k` their sum of terms; a step before
/// the run is the identity), and that recurrence runs eight samples to a
/// vector: one multiply and add per eight samples stays in the chain. The
/// same sums in another order: the result differs from the sample-by-sample
/// chain by roundings, each of which the later factors `d <= 1` only
/// shrink (`block_tests::scan_tolerance` bounds it). It depends on where a
/// run starts, not on the CPU (no FMA): a stream cut in chunks elsewhere
/// than at runs of [`RUN`] from its start agrees with one pass to those
/// roundings, not to the bit.
#[inline(always)]
fn scan(a: &mut Steps, y0: f64, y: &mut [f64; RUN]) {
    let mut b: Steps = ([1.0; WIDTH + RUN], [0.0; WIDTH + RUN]);
    compose(a, &mut b, 1);
    compose(&b, a, 2);
    compose(a, &mut b, 4);
    let mut prev = [y0; WIDTH];
    for (yv, (dv, cv)) in y.chunks_exact_mut(WIDTH).zip(
        b.0[WIDTH..]
            .chunks_exact(WIDTH)
            .zip(b.1[WIDTH..].chunks_exact(WIDTH)),
    ) {
        for i in 0..WIDTH {
            prev[i] = dv[i] * prev[i] + cv[i];
            yv[i] = prev[i];
        }
    }
}

impl<'a> Reader<'a> {
    /// The reader of the readings `temps` (K,) taken at `times` (K,) s (only
    /// read with a lag), `offset` added to each reading.
    pub(super) fn new(
        temps: &'a [f64],
        times: &'a [f64],
        offset: f64,
        range: Range,
        lag: Option<Lag>,
    ) -> Self {
        Reader {
            temps,
            times,
            offset,
            range,
            lag: lag.map(|l| (l.tau, l.state)),
            decay: Decay::new(lag.map_or(1.0, |l| l.tau)),
        }
    }

    /// The last sample read with a lag: what the next chunk continues from.
    pub(super) fn last_lag(&self) -> Option<LagState> {
        self.lag.and_then(|(_, state)| state)
    }

    /// Offsets and flags of the samples `s0 ..` (as many as `xs` holds).
    /// Inlined into the block pass so that it is compiled with its target
    /// features (the lag's [`Self::dies`] has its own).
    #[inline(always)]
    pub(super) fn block(
        &mut self,
        s0: usize,
        xs: &mut [f64],
        flags: &mut [i8],
    ) -> Result<(), CoreError> {
        if self.lag.is_some() {
            for (r, (xr, fr)) in xs.chunks_mut(RUN).zip(flags.chunks_mut(RUN)).enumerate() {
                self.lagged_run(s0 + r * RUN, xr, fr)?;
            }
            return Ok(());
        }
        // Without a lag the samples are independent: no branch per sample,
        // a non-finite reading is looked for only when the block holds one.
        let temps = &self.temps[s0..s0 + xs.len()];
        let (low, high, reference, offset) = (
            self.range.low,
            self.range.high,
            self.range.reference,
            self.offset,
        );
        let mut finite = true;
        for ((x, f), &t) in xs.iter_mut().zip(flags.iter_mut()).zip(temps) {
            let temp = t + offset;
            finite &= temp.is_finite();
            // `Range::offset` for a finite reading (a NaN is refused below),
            // as comparisons the vector min and max instructions implement
            // (`f64::max` and `min` also order NaN, which costs a blend).
            let c = if temp < low { low } else { temp };
            let c = if c > high { high } else { c };
            *x = c - reference;
            *f = i8::from(temp > high) - i8::from(temp < low);
        }
        if !finite {
            let l = temps
                .iter()
                .position(|t| !(t + offset).is_finite())
                .unwrap_or(0);
            return Err(not_finite(s0 + l, temps[l]));
        }
        Ok(())
    }

    /// The lagged reading of at most [`RUN`] samples `s0 ..`: their die
    /// temperatures ([`Self::dies`]), then the clamp.
    #[inline]
    fn lagged_run(&mut self, s0: usize, xs: &mut [f64], flags: &mut [i8]) -> Result<(), CoreError> {
        let mut die = [0.0f64; RUN];
        let n = xs.len();
        self.dies(s0, &mut die[..n])?;
        for ((x, f), &v) in xs.iter_mut().zip(flags.iter_mut()).zip(&die[..n]) {
            (*x, *f) = self.range.offset(v);
        }
        Ok(())
    }

    /// The die temperatures of at most [`RUN`] samples `s0 ..` (as many as
    /// `die` holds), carried on from the previous sample (at the start of a
    /// stream the first die temperature is its reading). What does not
    /// depend on the die temperature is computed sample by sample
    /// independently (the reading, the step `h`, the decay `d` and the
    /// constant `c` of [`step`]: vectorised), then the recurrence
    /// `y_k = d_k y_(k-1) + c_k` by [`scan`]. The one algorithm of the lag:
    /// [`super::lag_filter`] reads its die temperatures here too, in the
    /// same runs.
    ///
    /// Compiled apart from the pass, for the vector units the CPU has (as
    /// the pass: no FMA, so every build gives the same bits).
    pub(super) fn dies(&mut self, s0: usize, die: &mut [f64]) -> Result<(), CoreError> {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                // SAFETY: AVX-512F support was just detected.
                return unsafe { self.dies_avx512(s0, die) };
            }
            if std::arch::is_x86_feature_detected!("avx2") {
                // SAFETY: AVX2 support was just detected.
                return unsafe { self.dies_avx2(s0, die) };
            }
        }
        self.dies_portable(s0, die)
    }

    /// [`Self::dies`] for AVX-512F.
    ///
    /// # Safety
    /// The CPU must support AVX-512F.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f")]
    unsafe fn dies_avx512(&mut self, s0: usize, die: &mut [f64]) -> Result<(), CoreError> {
        self.dies_portable(s0, die)
    }

    /// [`Self::dies`] for AVX2.
    ///
    /// # Safety
    /// The CPU must support AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    unsafe fn dies_avx2(&mut self, s0: usize, die: &mut [f64]) -> Result<(), CoreError> {
        self.dies_portable(s0, die)
    }

    #[inline(always)]
    fn dies_portable(&mut self, s0: usize, die: &mut [f64]) -> Result<(), CoreError> {
        let n = die.len();
        let Some((tau, state)) = self.lag else {
            return Ok(());
        };
        if n == 0 {
            return Ok(());
        }
        let temps = &self.temps[s0..s0 + n];
        let times = &self.times[s0..s0 + n];
        let (prev, first) = match state {
            Some(p) => (p, 0),
            None => {
                let temp = temps[0] + self.offset;
                if !temp.is_finite() {
                    return Err(not_finite(s0, temps[0]));
                }
                die[0] = temp;
                let p = LagState {
                    t: times[0],
                    temperature: temp,
                    die: temp,
                };
                (p, 1)
            }
        };
        let m = n - first;
        // The readings and times with the previous sample in front.
        let (mut temp, mut time) = ([0.0f64; RUN + 1], [0.0f64; RUN + 1]);
        (temp[0], time[0]) = (prev.temperature, prev.t);
        let mut ok = true;
        for ((o, &r), (ot, &t)) in temp[1..=m]
            .iter_mut()
            .zip(&temps[first..])
            .zip(time[1..=m].iter_mut().zip(&times[first..]))
        {
            *o = r + self.offset;
            *ot = t;
            ok &= o.is_finite();
        }
        let mut h = [0.0f64; RUN];
        for (hl, w) in h[..m].iter_mut().zip(time[..=m].windows(2)) {
            *hl = w[1] - w[0];
            ok &= hl.is_finite() & (*hl >= 0.0);
        }
        if !ok {
            return Err(self.first_refused(s0 + first, prev.t));
        }
        let mut decay = self.decay;
        let mut base = [1.0f64; RUN];
        // At a constant rate every step has the cut of the last one: its
        // `exp` for all, without a test per sample.
        let key = decay.key;
        let same = h[..m]
            .iter()
            .fold(true, |a, &hl| a & (Decay::cut(hl).to_bits() == key));
        if same {
            base[..m].fill(decay.base);
        } else {
            for (b, &hl) in base[..m].iter_mut().zip(&h[..m]) {
                *b = decay.base(Decay::cut(hl));
            }
        }
        // Past the run's end the identity step: h = 0 from the last reading
        // to itself (d = 1 from base 1 without an `exp`, c = 0).
        let end = temp[m];
        temp[m + 1..].fill(end);
        let mut steps: Steps = ([1.0; WIDTH + RUN], [0.0; WIDTH + RUN]);
        let inv_tau = decay.inv_tau;
        for l in 0..RUN {
            let hl = h[l];
            let d = Decay::series(base[l], hl, Decay::cut(hl), inv_tau);
            steps.0[WIDTH + l] = d;
            steps.1[WIDTH + l] = step(temp[l], temp[l + 1], hl, tau, d);
        }
        let mut y = [0.0f64; RUN];
        scan(&mut steps, prev.die, &mut y);
        die[first..].copy_from_slice(&y[..m]);
        let last = if m > 0 { y[m - 1] } else { prev.die };
        self.lag = Some((
            tau,
            Some(LagState {
                t: time[m],
                temperature: temp[m],
                die: last,
            }),
        ));
        self.decay = decay;
        Ok(())
    }

    /// The first sample from `s` on whose reading is not finite or whose
    /// time runs back (from `t`, the previous sample's): looked for only once
    /// a run found one.
    #[cold]
    fn first_refused(&self, s: usize, mut t: f64) -> CoreError {
        for (l, (&reading, &now)) in self.temps[s..].iter().zip(&self.times[s..]).enumerate() {
            if !(reading + self.offset).is_finite() {
                return not_finite(s + l, reading);
            }
            let h = now - t;
            if !(h.is_finite() && h >= 0.0) {
                return backwards(s + l, h);
            }
            t = now;
        }
        unreachable_refusal()
    }
}

#[cold]
fn unreachable_refusal() -> CoreError {
    CoreError::Parameter("a temperature run was refused without a bad sample".to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every build of the lagged reading the CPU can run (portable, AVX2,
    /// AVX-512F) gives the same bits: no FMA, the same operations in the
    /// same order (vectorised in an optimised build: `cargo test --release`),
    /// at a constant rate and with steps that change (the decay's `exp`
    /// taken again) or are zero.
    #[test]
    fn every_build_of_the_lag_gives_the_same_bits() {
        let k = 1000;
        let mut times = vec![0.0f64; k];
        for s in 1..k {
            let h = match s % 11 {
                0 => 0.0,
                3 => 0.25,
                _ => 0.005,
            };
            times[s] = times[s - 1] + if s < 400 { 0.005 } else { h };
        }
        let temps: Vec<f64> = (0..k)
            .map(|s| 300.0 + 30.0 * (s as f64 * 0.013).sin())
            .collect();
        let range = Range {
            reference: 20.0,
            low: -40.0,
            high: 85.0,
        };
        // 0: portable, 1: AVX2, 2: AVX-512F.
        let run = |build: u8| {
            let lag = Lag {
                tau: 7.0,
                state: None,
            };
            let mut reader = Reader::new(&temps, &times, -273.15, range, Some(lag));
            let mut die = vec![0.0f64; k];
            for (r, chunk) in die.chunks_mut(RUN).enumerate() {
                match build {
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: only builds whose features were detected.
                    1 => unsafe { reader.dies_avx2(r * RUN, chunk) },
                    #[cfg(target_arch = "x86_64")]
                    // SAFETY: as above.
                    2 => unsafe { reader.dies_avx512(r * RUN, chunk) },
                    _ => reader.dies_portable(r * RUN, chunk),
                }
                .unwrap();
            }
            die.iter().map(|v| v.to_bits()).collect::<Vec<_>>()
        };
        let want = run(0);
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2") {
                assert!(run(1) == want, "avx2");
            }
            if std::arch::is_x86_feature_detected!("avx512f") {
                assert!(run(2) == want, "avx512");
            }
        }
        assert_eq!(want.len(), k);
    }
}
