//! Delimited numeric text (CSV, TSV, whitespace-separated): rows parsed into
//! buffers and buffers formatted into rows.
//!
//! The caller does the file I/O and the layout detection (delimiter, header,
//! column roles): it hands [`parse_rows`] a chunk of bytes and gets back a
//! (rows, columns) float64 buffer of the numeric columns, an int64 buffer of the
//! integer columns (nanosecond time stamps, which float64 would round), the text
//! columns, and how many bytes and lines it consumed, so that a file streams in
//! chunks that end anywhere. [`format_rows`] is the way back: columns of
//! float64, int64 or text into delimited rows, floats as the shortest text that
//! reads back as the same float64.

mod format;
mod parse;

pub use format::{format_bound, format_rows, format_rows_into, Column, FloatStyle};
pub use parse::{parse_rows, FieldKind, TextError, TextLayout, TextRows};

#[cfg(test)]
mod tests;
