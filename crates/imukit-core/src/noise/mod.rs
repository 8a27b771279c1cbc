//! Noise characterisation of rate data (gyroscope rad/s, accelerometer m/s^2):
//! the Allan family of variances (overlapping, modified, total) over a set of
//! averaging factors `m` (tau = m / rate).
//!
//! One algorithm serves both a whole array in memory and a recording fed chunk
//! by chunk: [`AllanAccumulator`] keeps, per axis, a ring of the last few
//! cumulative sums (its length is set by the largest averaging factor, never by
//! the number of samples), so streaming a file gives the same values as the
//! one-shot [`allan_variance`], which is the accumulator fed once. Factors too
//! long for a memory budget are left out of the ring: the accumulator hands out
//! its cumulative values ([`AllanAccumulator::take_cumulative`]) for the caller to
//! store (a temporary file), and [`second_difference_squares`],
//! [`second_difference_sums`] and [`modified_recursion`] sum them back block by
//! block.
//!
//! Precision: the cumulative sums of the centred data are kept compensated, and
//! every per-tau sum of squares is accumulated in fixed blocks of absolute sample
//! index followed by a compensated total, so the result does not depend on how
//! the data was chunked and stays within ~1e-12 relative of the exact value on
//! 1e8 samples.

mod allan;
mod compensated;

pub use allan::{
    allan_variance, max_factor, modified_recursion, second_difference_squares,
    second_difference_sums, AllanAccumulator, AllanVariance, Method,
};
