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

/// The most bytes a float takes in either style: a sign, 17 digits, the point and
/// a three-digit exponent (`-1.2345678901234567e-308`); the fixed forms are shorter.
const FLOAT_MAX: usize = 24;
/// The most bytes an int64 takes (`-9223372036854775808`).
const INT_MAX: usize = 20;

/// A byte slice filled from the front; its caller sized it with [`format_bound`],
/// so a write past its end is a bug (and panics).
struct Cursor<'b> {
    buf: &'b mut [u8],
    pos: usize,
}

impl Cursor<'_> {
    #[inline]
    fn put(&mut self, s: &[u8]) {
        let end = self.pos + s.len();
        self.buf[self.pos..end].copy_from_slice(s);
        self.pos = end;
    }

    /// `s` of at most 32 bytes in two fixed-size, possibly overlapping moves: a
    /// float's text is short, and a call of `memcpy` for each costs more than the copy.
    #[inline]
    fn put_short(&mut self, s: &[u8]) {
        let n = s.len();
        let dst = &mut self.buf[self.pos..self.pos + n];
        if n >= 16 {
            dst[..16].copy_from_slice(&s[..16]);
            dst[n - 16..].copy_from_slice(&s[n - 16..]);
        } else if n >= 8 {
            dst[..8].copy_from_slice(&s[..8]);
            dst[n - 8..].copy_from_slice(&s[n - 8..]);
        } else if n >= 4 {
            dst[..4].copy_from_slice(&s[..4]);
            dst[n - 4..].copy_from_slice(&s[n - 4..]);
        } else {
            dst.copy_from_slice(s);
        }
        self.pos += n;
    }

    #[inline]
    fn byte(&mut self, b: u8) {
        self.buf[self.pos] = b;
        self.pos += 1;
    }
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

/// The shortest round-trip text of a finite `v` outside [1e-4, 1e16), spelt as
/// Python's `repr`: żmij finds the digits; its spelling differs in [1e-5, 1e-4)
/// (`0.0000706` for Python's `7.06e-05`) and may in exponents (`1.5e-7` for
/// `1.5e-07`).
fn write_shortest_outside(v: f64, digits: &mut zmij::Buffer, out: &mut Cursor<'_>) {
    let s = digits.format_finite(v).as_bytes();
    let (sign, body) = match s.split_first() {
        Some((b'-', rest)) => (&s[..1], rest),
        _ => (&s[..0], s),
    };
    if let Some(d) = body.strip_prefix(b"0.0000") {
        out.put(sign);
        out.byte(d[0]);
        if d.len() > 1 {
            out.byte(b'.');
            out.put(&d[1..]);
        }
        out.put(b"e-05");
    } else if let Some(e) = memchr::memchr(b'e', body) {
        out.put(sign);
        out.put(&body[..=e]);
        let (exp_sign, exp) = match body[e + 1] {
            b'-' => (b'-', &body[e + 2..]),
            b'+' => (b'+', &body[e + 2..]),
            _ => (b'+', &body[e + 1..]),
        };
        out.byte(exp_sign);
        if exp.len() < 2 {
            out.byte(b'0');
        }
        out.put(exp);
    } else {
        out.put(s);
    }
}

/// Per-thread scratch: the float digit buffers.
struct Scratch {
    digits: zmij::Buffer,
    itoa: itoa::Buffer,
    text: Vec<u8>,
}

#[inline]
fn write_float(v: f64, style: FloatStyle, scratch: &mut Scratch, out: &mut Cursor<'_>) {
    let a = v.abs();
    if style == FloatStyle::Shortest && (1e-4..1e16).contains(&a) {
        // repr's fixed notation, which is żmij's in this range (no NaN here)
        out.put_short(scratch.digits.format_finite(v).as_bytes());
    } else if v.is_nan() {
        out.put(b"nan");
    } else if v.is_infinite() {
        out.put(if v > 0.0 { b"inf" } else { b"-inf" });
    } else {
        match style {
            FloatStyle::Shortest => write_shortest_outside(v, &mut scratch.digits, out),
            FloatStyle::Significant(d) => {
                scratch.text.clear();
                write_significant(v, d, &mut scratch.text);
                out.put(&scratch.text);
            }
        }
    }
}

/// Rows below which one thread formats a whole table (a thread's start costs more).
const ROWS_PER_THREAD: usize = 10_000;

/// The rows `range` of `columns` written into `out` from its start; returns the
/// bytes written (the columns are checked; `out` holds [`range_bound`] bytes).
fn format_range(
    columns: &[Column<'_>],
    range: std::ops::Range<usize>,
    delimiter: u8,
    style: FloatStyle,
    out: &mut [u8],
) -> usize {
    let mut out = Cursor { buf: out, pos: 0 };
    let mut scratch = Scratch {
        digits: zmij::Buffer::new(),
        itoa: itoa::Buffer::new(),
        text: Vec::new(),
    };
    for r in range {
        for (k, c) in columns.iter().enumerate() {
            if k > 0 {
                out.byte(delimiter);
            }
            match c {
                Column::Float(v) => write_float(v[r], style, &mut scratch, &mut out),
                Column::Int(v) => out.put_short(scratch.itoa.format(v[r]).as_bytes()),
                Column::Text(v) => out.put(v[r].as_bytes()),
            }
        }
        out.byte(b'\n');
    }
    out.pos
}

/// The most bytes the rows `range` of `columns` take.
fn range_bound(columns: &[Column<'_>], range: std::ops::Range<usize>) -> usize {
    let mut per_row = columns.len(); // the delimiters and the line end
    let mut text = 0;
    for c in columns {
        match c {
            Column::Float(_) => per_row += FLOAT_MAX,
            Column::Int(_) => per_row += INT_MAX,
            Column::Text(v) => text += v[range.clone()].iter().map(String::len).sum::<usize>(),
        }
    }
    per_row * range.len() + text
}

/// The most bytes [`format_rows_into`] writes for `columns` (all of one length):
/// the size of the buffer to give it.
pub fn format_bound(columns: &[Column<'_>]) -> usize {
    let rows = columns.iter().map(Column::len).min().unwrap_or(0);
    range_bound(columns, 0..rows)
}

/// The number of rows, after checking that `columns` can be written.
fn checked_rows(columns: &[Column<'_>], delimiter: u8) -> Result<usize, CoreError> {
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
    Ok(rows)
}

/// Write the rows of `columns` (all of one length) into `out` from its start,
/// fields split by `delimiter`, each row ended by `\n`; returns the number of
/// bytes written. `out` must hold at least [`format_bound`] bytes (a buffer the
/// caller reuses from chunk to chunk: no allocation here).
///
/// Non-finite floats are written `nan`, `inf`, `-inf`. Errors: columns of
/// different lengths, no columns, a text field holding the delimiter or a line
/// break (it would shift every later field of its row), `out` too small.
pub fn format_rows_into(
    columns: &[Column<'_>],
    delimiter: u8,
    style: FloatStyle,
    out: &mut [u8],
) -> Result<usize, CoreError> {
    let rows = checked_rows(columns, delimiter)?;
    let need = range_bound(columns, 0..rows);
    if out.len() < need {
        return Err(CoreError::Shape(format!(
            "the output buffer holds {} bytes; these {rows} rows may need {need}",
            out.len()
        )));
    }
    // Large tables are formatted in row blocks, one per core (each row's text
    // depends only on the row), each into its own part of `out` (sized by its
    // bound), then moved together in order.
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    let threads = if rows >= 4 * ROWS_PER_THREAD {
        threads
    } else {
        1
    };
    if threads <= 1 {
        return Ok(format_range(columns, 0..rows, delimiter, style, out));
    }
    let per = rows.div_ceil(threads);
    let ranges: Vec<_> = (0..threads)
        .map(|t| (t * per).min(rows)..((t + 1) * per).min(rows))
        .collect();
    let mut parts = Vec::with_capacity(threads);
    let mut rest = &mut out[..];
    let mut starts = Vec::with_capacity(threads);
    let mut at = 0;
    for r in &ranges {
        let (part, tail) = rest.split_at_mut(range_bound(columns, r.clone()));
        starts.push(at);
        at += part.len();
        parts.push(part);
        rest = tail;
    }
    let lens: Vec<usize> = std::thread::scope(|scope| {
        let mut parts = parts.into_iter().zip(ranges);
        let (first, first_range) = parts.next().expect("at least two parts");
        let handles: Vec<_> = parts
            .map(|(part, range)| {
                scope.spawn(move || format_range(columns, range, delimiter, style, part))
            })
            .collect();
        let mut lens = vec![format_range(columns, first_range, delimiter, style, first)];
        lens.extend(
            handles
                .into_iter()
                .map(|h| h.join().expect("a formatting thread does not panic")),
        );
        lens
    });
    let mut end = lens[0];
    for (&start, &len) in starts.iter().zip(&lens).skip(1) {
        out.copy_within(start..start + len, end);
        end += len;
    }
    Ok(end)
}

/// Append the rows of `columns` (all of one length) to `out`, as
/// [`format_rows_into`] writes them; returns the number of rows.
pub fn format_rows(
    columns: &[Column<'_>],
    delimiter: u8,
    style: FloatStyle,
    out: &mut Vec<u8>,
) -> Result<usize, CoreError> {
    let rows = checked_rows(columns, delimiter)?;
    let start = out.len();
    out.resize(start + range_bound(columns, 0..rows), 0);
    let written = format_rows_into(columns, delimiter, style, &mut out[start..]);
    out.truncate(start + *written.as_ref().unwrap_or(&0));
    written.map(|_| rows)
}
