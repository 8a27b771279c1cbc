//! Columns of float64, int64 or text into delimited rows of text.

use std::io::Write;

use ndarray::ArrayView1;

use crate::CoreError;

/// One output column.
#[derive(Debug, Clone)]
pub enum Column<'a> {
    /// float64 values, written as [`FloatStyle`] says.
    Float(ArrayView1<'a, f64>),
    /// int64 values (nanosecond stamps, counters), written exactly.
    Int(ArrayView1<'a, i64>),
    /// Text, written as it is (it must not hold the delimiter or a line break).
    Text(&'a [String]),
}

impl Column<'_> {
    fn len(&self) -> usize {
        match self {
            Column::Float(v) => v.len(),
            Column::Int(v) => v.len(),
            Column::Text(v) => v.len(),
        }
    }
}

/// How floats are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FloatStyle {
    /// The shortest text that reads back as the same float64 (`0.02984`, not
    /// `0.029839999999999998`), spelt as Python's `repr` (`7.06e-05`, `1e+16`).
    Shortest,
    /// This many significant digits (1..=17), as C's `%.Ng`.
    Significant(u8),
}

/// `v` as C's `%.{digits}g` would write it: the exponent form when the decimal
/// exponent is below -4 or at least `digits`, trailing zeros removed.
fn write_significant(v: f64, digits: u8, out: &mut Vec<u8>) {
    let p = usize::from(digits.clamp(1, 17));
    if v == 0.0 {
        out.extend_from_slice(if v.is_sign_negative() { b"-0" } else { b"0" });
        return;
    }
    let sci = format!("{:.*e}", p - 1, v);
    let (mantissa, exp) = sci.split_once('e').expect("the e format has an exponent");
    let exp: i32 = exp.parse().expect("the e format's exponent is an integer");
    let trim = |s: &str| -> String {
        if s.contains('.') {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        } else {
            s.to_string()
        }
    };
    if exp < -4 || exp >= p as i32 {
        let sign = if exp < 0 { '-' } else { '+' };
        let _ = write!(out, "{}e{sign}{:02}", trim(mantissa), exp.abs());
    } else {
        let decimals = (p as i32 - 1 - exp) as usize;
        out.extend_from_slice(trim(&format!("{v:.decimals$}")).as_bytes());
    }
}

/// The shortest round-trip text of a finite `v`, spelt as Python's `repr`: żmij
/// finds the digits; its spelling differs in [1e-5, 1e-4) (`0.0000706` for
/// Python's `7.06e-05`) and may in exponents (`1.5e-7` for `1.5e-07`).
fn write_shortest(v: f64, digits: &mut zmij::Buffer, out: &mut Vec<u8>) {
    let s = digits.format_finite(v).as_bytes();
    let (sign, body) = match s.split_first() {
        Some((b'-', rest)) => (&s[..1], rest),
        _ => (&s[..0], s),
    };
    if let Some(d) = body.strip_prefix(b"0.0000") {
        out.extend_from_slice(sign);
        out.push(d[0]);
        if d.len() > 1 {
            out.push(b'.');
            out.extend_from_slice(&d[1..]);
        }
        out.extend_from_slice(b"e-05");
    } else if let Some(e) = memchr::memchr(b'e', body) {
        out.extend_from_slice(sign);
        out.extend_from_slice(&body[..=e]);
        let (exp_sign, exp) = match body[e + 1] {
            b'-' => (b'-', &body[e + 2..]),
            b'+' => (b'+', &body[e + 2..]),
            _ => (b'+', &body[e + 1..]),
        };
        out.push(exp_sign);
        if exp.len() < 2 {
            out.push(b'0');
        }
        out.extend_from_slice(exp);
    } else {
        out.extend_from_slice(s);
    }
}

fn write_float(v: f64, style: FloatStyle, digits: &mut zmij::Buffer, out: &mut Vec<u8>) {
    if v.is_nan() {
        out.extend_from_slice(b"nan");
    } else if v.is_infinite() {
        out.extend_from_slice(if v > 0.0 { b"inf" } else { b"-inf" });
    } else {
        match style {
            FloatStyle::Shortest => write_shortest(v, digits, out),
            FloatStyle::Significant(d) => write_significant(v, d, out),
        }
    }
}

/// Rows below which one thread formats a whole table (a thread's start costs more).
const ROWS_PER_THREAD: usize = 10_000;

/// The rows `range` of `columns` appended to `out` (the columns are checked).
fn format_range(
    columns: &[Column<'_>],
    range: std::ops::Range<usize>,
    delimiter: u8,
    style: FloatStyle,
    out: &mut Vec<u8>,
) {
    // about the longest shortest float (-1.2345678901234567e-100) per field: reserved,
    // not touched, so that the buffer is not copied as it grows
    out.reserve(range.len() * columns.len() * 24);
    let mut digits = zmij::Buffer::new();
    let mut itoa = itoa::Buffer::new();
    for r in range {
        for (k, c) in columns.iter().enumerate() {
            if k > 0 {
                out.push(delimiter);
            }
            match c {
                Column::Float(v) => write_float(v[r], style, &mut digits, out),
                Column::Int(v) => out.extend_from_slice(itoa.format(v[r]).as_bytes()),
                Column::Text(v) => out.extend_from_slice(v[r].as_bytes()),
            }
        }
        out.push(b'\n');
    }
}

/// Append the rows of `columns` (all of one length) to `out`, fields split by
/// `delimiter`, each row ended by `\n`; returns the number of rows.
///
/// Non-finite floats are written `nan`, `inf`, `-inf`. Errors: columns of
/// different lengths, no columns, a text field holding the delimiter or a line
/// break (it would shift every later field of its row).
pub fn format_rows(
    columns: &[Column<'_>],
    delimiter: u8,
    style: FloatStyle,
    out: &mut Vec<u8>,
) -> Result<usize, CoreError> {
    let Some(first) = columns.first() else {
        return Err(CoreError::Shape("no columns to write".into()));
    };
    let rows = first.len();
    if let Some((k, c)) = columns.iter().enumerate().find(|(_, c)| c.len() != rows) {
        return Err(CoreError::Shape(format!(
            "column {} has {} rows, column 1 has {rows}: all columns must have one length",
            k + 1,
            c.len()
        )));
    }
    for (k, c) in columns.iter().enumerate() {
        if let Column::Text(v) = c {
            if let Some((r, s)) = v.iter().enumerate().find(|(_, s)| {
                s.bytes()
                    .any(|b| b == delimiter || b == b'\n' || b == b'\r')
            }) {
                return Err(CoreError::Parameter(format!(
                    "column {}, row {}: the text {s:?} holds the delimiter or a line break",
                    k + 1,
                    r + 1
                )));
            }
        }
    }
    // Large tables are formatted in row blocks, one per core (each row's text
    // depends only on the row), and joined in order.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    let threads = if rows >= 4 * ROWS_PER_THREAD {
        threads
    } else {
        1
    };
    let per = rows.div_ceil(threads.max(1));
    if threads <= 1 {
        format_range(columns, 0..rows, delimiter, style, out);
        return Ok(rows);
    }
    let parts: Vec<Vec<u8>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads)
            .map(|t| {
                let range = (t * per).min(rows)..((t + 1) * per).min(rows);
                scope.spawn(move || {
                    let mut part = Vec::new();
                    format_range(columns, range, delimiter, style, &mut part);
                    part
                })
            })
            .collect();
        format_range(columns, 0..per.min(rows), delimiter, style, out);
        handles
            .into_iter()
            .map(|h| h.join().expect("a formatting thread does not panic"))
            .collect()
    });
    out.reserve(parts.iter().map(Vec::len).sum());
    for part in parts {
        out.extend_from_slice(&part);
    }
    Ok(rows)
}
