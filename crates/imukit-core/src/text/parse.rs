//! Rows of delimited text into float64 / int64 / text buffers, chunk by chunk.

use std::fmt;

use ndarray::Array2;

use crate::CoreError;

/// What one field of every row holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldKind {
    /// A float64 (decimal, exponent, `nan`, `inf`), into [`TextRows::floats`].
    Float,
    /// An integer that must stay exact (nanosecond stamps), into [`TextRows::ints`].
    Int,
    /// Any text (labels), trimmed, into [`TextRows::texts`].
    Text,
    /// Counted but not read.
    Skip,
}

/// The layout every row of a file shares: its delimiter and one kind per field.
#[derive(Debug, Clone)]
pub struct TextLayout {
    delimiter: Option<u8>,
    kinds: Vec<FieldKind>,
    names: Vec<String>,
    text_slot: Vec<usize>,
    n_float: usize,
    n_int: usize,
    n_text: usize,
}

impl TextLayout {
    /// A layout of `kinds.len()` fields split by `delimiter` (`None`: runs of
    /// spaces and tabs); `names` (one per field) name the columns in messages.
    pub fn new(
        delimiter: Option<u8>,
        kinds: Vec<FieldKind>,
        names: Vec<String>,
    ) -> Result<Self, CoreError> {
        if kinds.is_empty() {
            return Err(CoreError::Shape(
                "a text layout needs at least one field".into(),
            ));
        }
        if names.len() != kinds.len() {
            return Err(CoreError::Shape(format!(
                "{} names for {} fields: give one name per field",
                names.len(),
                kinds.len()
            )));
        }
        if let Some(d) = delimiter {
            if !d.is_ascii() || matches!(d, b'\n' | b'\r' | b'#') || d.is_ascii_alphanumeric() {
                return Err(CoreError::Parameter(format!(
                    "the delimiter {:?} cannot separate fields (a line break, '#', a letter, a \
                     digit or not ASCII)",
                    d as char
                )));
            }
        }
        let mut text_slot = vec![usize::MAX; kinds.len()];
        let mut n_text = 0;
        for (k, kind) in kinds.iter().enumerate() {
            if *kind == FieldKind::Text {
                text_slot[k] = n_text;
                n_text += 1;
            }
        }
        let count = |w: FieldKind| kinds.iter().filter(|&&k| k == w).count();
        Ok(TextLayout {
            delimiter,
            n_float: count(FieldKind::Float),
            n_int: count(FieldKind::Int),
            n_text,
            kinds,
            names,
            text_slot,
        })
    }

    /// Fields per row.
    pub fn n_fields(&self) -> usize {
        self.kinds.len()
    }
}

/// The rows parsed from one chunk of text.
#[derive(Debug, Clone)]
pub struct TextRows {
    /// (rows, float fields) in field order.
    pub floats: Array2<f64>,
    /// (rows, int fields) in field order.
    pub ints: Array2<i64>,
    /// One vector of `rows` strings per text field, in field order.
    pub texts: Vec<Vec<String>>,
    /// Bytes of the chunk consumed: whole lines (and the last partial line at the end).
    pub consumed: usize,
    /// Lines consumed, comment and blank lines included.
    pub lines: usize,
}

impl TextRows {
    /// Rows parsed.
    pub fn rows(&self) -> usize {
        self.floats.nrows()
    }
}

/// Why a chunk of text cannot be read: a message naming the column, the 1-based
/// line, and the byte offset within the chunk where one applies (bad UTF-8).
#[derive(Debug, Clone, PartialEq)]
pub struct TextError {
    /// 1-based line number (counted from `first_line`).
    pub line: usize,
    /// Byte offset within the chunk, for text that is not UTF-8.
    pub offset: Option<usize>,
    /// What is wrong, naming the column.
    pub message: String,
}

impl fmt::Display for TextError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "line {}: {}", self.line, self.message)
    }
}

impl std::error::Error for TextError {}

/// A field as Python's `repr` would quote it in a message (at most 40 characters).
fn quote(field: &[u8]) -> String {
    let text = String::from_utf8_lossy(field);
    let mut body = String::new();
    for c in text.chars().take(40) {
        match c {
            '\'' => body.push_str("\\'"),
            c if c.is_control() => body.extend(c.escape_default()),
            c => body.push(c),
        }
    }
    format!("'{body}'")
}

enum IntFail {
    NotInteger,
    Overflow,
}

/// An optionally signed run of decimal digits as i64, exactly.
fn parse_i64(s: &[u8]) -> Result<i64, IntFail> {
    let (neg, digits) = match s.first() {
        Some(b'-') => (true, &s[1..]),
        Some(b'+') => (false, &s[1..]),
        _ => (false, s),
    };
    if digits.is_empty() || !digits.iter().all(u8::is_ascii_digit) {
        return Err(IntFail::NotInteger);
    }
    let mut v: i64 = 0;
    for &d in digits {
        let d = i64::from(d - b'0');
        // accumulate negatively so that i64::MIN is representable
        v = v
            .checked_mul(10)
            .and_then(|v| v.checked_sub(d))
            .ok_or(IntFail::Overflow)?;
    }
    if neg {
        Ok(v)
    } else {
        v.checked_neg().ok_or(IntFail::Overflow)
    }
}

/// The part of a line that holds data: without the line end and a `#` comment.
fn data_part(line: &[u8]) -> &[u8] {
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    match line.iter().position(|&b| b == b'#') {
        Some(i) => &line[..i],
        None => line,
    }
}

struct Sink {
    floats: Vec<f64>,
    ints: Vec<i64>,
    texts: Vec<Vec<String>>,
}

/// Powers of ten that are exact float64 values (10^0 ..= 10^15).
const POW10: [f64; 16] = [
    1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
];

/// The value of a plain decimal, `[+-]digits` or `[+-]digits.digits` with at most
/// 15 digits and no exponent or spaces (what recordings hold: `-19`, `0.01`), or
/// None for anything else (left to the general parser).
///
/// Exact: the digits form an integer m < 10^15 < 2^53 and 10^k (k <= 15) is a
/// float64 too, so m / 10^k is one correctly rounded division, the float64
/// nearest the decimal, as the general parser gives it.
#[inline]
fn plain_decimal(s: &[u8]) -> Option<f64> {
    let (neg, body) = match s.first()? {
        b'-' => (true, &s[1..]),
        b'+' => (false, &s[1..]),
        _ => (false, s),
    };
    if body.len() > 16 {
        return None;
    }
    let mut m: u64 = 0;
    let mut i = 0;
    while i < body.len() && body[i].is_ascii_digit() {
        m = m * 10 + u64::from(body[i] - b'0');
        i += 1;
    }
    let int_digits = i;
    if int_digits == 0 {
        return None;
    }
    let mut frac = 0;
    if i < body.len() {
        if body[i] != b'.' {
            return None;
        }
        i += 1;
        let from = i;
        while i < body.len() && body[i].is_ascii_digit() {
            m = m * 10 + u64::from(body[i] - b'0');
            i += 1;
        }
        frac = i - from;
        if frac == 0 || i != body.len() {
            return None;
        }
    }
    if int_digits + frac > 15 {
        return None;
    }
    let v = m as f64 / POW10[frac];
    Some(if neg { -v } else { v })
}

impl TextLayout {
    /// One field `field` of kind `self.kinds[k]` into `sink`; the first malformed
    /// field's message into `bad`.
    #[inline]
    fn take(&self, field: &[u8], k: usize, sink: &mut Sink, bad: &mut Option<String>) {
        match self.kinds[k] {
            FieldKind::Float => {
                if let Some(v) = plain_decimal(field) {
                    sink.floats.push(v);
                    return;
                }
                let f = field.trim_ascii();
                match fast_float2::parse::<f64, _>(f) {
                    Ok(v) => sink.floats.push(v),
                    Err(_) => {
                        *bad = Some(format!(
                            "column '{}': {} is not a number",
                            self.names[k],
                            quote(f)
                        ))
                    }
                }
            }
            FieldKind::Int => {
                let f = field.trim_ascii();
                match parse_i64(f) {
                    Ok(v) => sink.ints.push(v),
                    Err(why) => {
                        let what = match why {
                            IntFail::Overflow => "does not fit a 64-bit integer",
                            IntFail::NotInteger if fast_float2::parse::<f64, _>(f).is_ok() => {
                                "is not an integer like the rows before it"
                            }
                            IntFail::NotInteger => "is not a number",
                        };
                        *bad = Some(format!("column '{}': {} {what}", self.names[k], quote(f)));
                    }
                }
            }
            FieldKind::Text => sink.texts[self.text_slot[k]]
                .push(String::from_utf8_lossy(field.trim_ascii()).into_owned()),
            FieldKind::Skip => {}
        }
    }

    /// Parse one line's fields into `sink`; Err(message) when the line is malformed.
    fn parse_line(&self, data: &[u8], sink: &mut Sink) -> Result<(), String> {
        let n = self.kinds.len();
        let mut found = 0usize;
        let mut bad: Option<String> = None;
        match self.delimiter {
            Some(d) => {
                // fields are a few bytes: a plain scan beats memchr's set-up
                let mut rest = data;
                loop {
                    let end = rest.iter().position(|&b| b == d);
                    let field = end.map_or(rest, |e| &rest[..e]);
                    if found < n && bad.is_none() {
                        self.take(field, found, sink, &mut bad);
                    }
                    found += 1;
                    match end {
                        Some(e) => rest = &rest[e + 1..],
                        None => break,
                    }
                }
            }
            None => {
                for field in data
                    .split(|b| b.is_ascii_whitespace())
                    .filter(|f| !f.is_empty())
                {
                    if found < n && bad.is_none() {
                        self.take(field, found, sink, &mut bad);
                    }
                    found += 1;
                }
            }
        }
        // a wrong number of fields is the first thing to say (a truncated line often
        // also ends in a bad number)
        if found < n {
            return Err(format!("expected {n} fields, found {found} (truncated?)"));
        }
        if found > n {
            return Err(format!(
                "expected {n} fields (as in the header), found {found}"
            ));
        }
        match bad {
            Some(msg) => Err(msg),
            None => Ok(()),
        }
    }
}

/// Parse at most `max_rows` data rows from `text`.
///
/// Blank lines and `#` comments (whole lines, or the end of a line) are skipped.
/// Unless `at_end`, the text after the last line break is a partial line, left
/// for the next chunk (`consumed` says where to resume); at the end of the file
/// it is the last row. `first_line` is the 1-based line number of the chunk's
/// first line, for messages.
///
/// Errors: a row with fewer or more fields than the layout, a field that is not
/// a number (or not an integer, for [`FieldKind::Int`]), text that is not UTF-8;
/// each names the line (and the column, or the byte offset).
pub fn parse_rows(
    text: &[u8],
    layout: &TextLayout,
    first_line: usize,
    max_rows: usize,
    at_end: bool,
) -> Result<TextRows, TextError> {
    let end = if at_end {
        text.len()
    } else {
        memchr::memrchr(b'\n', text).map_or(0, |i| i + 1)
    };
    // at most max_rows lines hold at most max_rows rows: that region can be parsed
    // in parts, one per core, and joined in order
    let region = memchr::memchr_iter(b'\n', &text[..end])
        .nth(max_rows.saturating_sub(1))
        .map_or(end, |i| i + 1);
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get().min(4));
    if max_rows == 0 || threads < 2 || region < 2 * PARALLEL_BYTES {
        return parse_seq(&text[..end], layout, first_line, max_rows);
    }
    let mut cuts = vec![0];
    for t in 1..threads {
        let at = (region * t / threads).max(*cuts.last().expect("cuts start at 0"));
        let cut = memchr::memchr(b'\n', &text[at..region]).map_or(region, |i| at + i + 1);
        cuts.push(cut);
    }
    cuts.push(region);
    let parts: Vec<&[u8]> = cuts.windows(2).map(|w| &text[w[0]..w[1]]).collect();
    // line numbers: every part but the last ends with a line break
    let mut starts = vec![first_line];
    for p in &parts[..parts.len() - 1] {
        starts.push(starts.last().expect("starts") + memchr::memchr_iter(b'\n', p).count());
    }
    let results: Vec<Result<TextRows, TextError>> = std::thread::scope(|scope| {
        let handles: Vec<_> = parts[1..]
            .iter()
            .zip(&starts[1..])
            .map(|(&p, &line)| scope.spawn(move || parse_seq(p, layout, line, max_rows)))
            .collect();
        let mut out = vec![parse_seq(parts[0], layout, first_line, max_rows)];
        out.extend(
            handles
                .into_iter()
                .map(|h| h.join().expect("a parsing thread does not panic")),
        );
        out
    });
    let mut pieces = Vec::with_capacity(results.len() + 1);
    for (r, &cut) in results.into_iter().zip(&cuts) {
        // the first error in file order; its byte offset counted from the chunk's start
        pieces.push(r.map_err(|e| TextError {
            offset: e.offset.map(|o| o + cut),
            ..e
        })?);
    }
    let rows: usize = pieces.iter().map(TextRows::rows).sum();
    if rows < max_rows && region < end {
        // comment or blank lines among the region's: the rest row by row
        pieces.push(parse_seq(
            &text[region..end],
            layout,
            first_line + pieces.iter().map(|p| p.lines).sum::<usize>(),
            max_rows - rows,
        )?);
    }
    Ok(join(pieces, layout))
}

/// Bytes per thread below which a chunk is parsed by one thread.
const PARALLEL_BYTES: usize = 1 << 19;

/// Consecutive parsed pieces as one.
fn join(pieces: Vec<TextRows>, layout: &TextLayout) -> TextRows {
    let rows: usize = pieces.iter().map(TextRows::rows).sum();
    let mut floats = Vec::with_capacity(rows * layout.n_float);
    let mut ints = Vec::with_capacity(rows * layout.n_int);
    let mut texts: Vec<Vec<String>> = vec![Vec::with_capacity(rows); layout.n_text];
    let (mut consumed, mut lines) = (0, 0);
    for p in pieces {
        floats.extend_from_slice(p.floats.as_slice().expect("a parsed buffer is contiguous"));
        ints.extend_from_slice(p.ints.as_slice().expect("a parsed buffer is contiguous"));
        for (all, part) in texts.iter_mut().zip(p.texts) {
            all.extend(part);
        }
        consumed += p.consumed;
        lines += p.lines;
    }
    TextRows {
        floats: Array2::from_shape_vec((rows, layout.n_float), floats)
            .expect("one float per float field per row"),
        ints: Array2::from_shape_vec((rows, layout.n_int), ints)
            .expect("one int per int field per row"),
        texts,
        consumed,
        lines,
    }
}

/// [`parse_rows`] of all of `text` (whole lines, the last one may lack its line end).
fn parse_seq(
    text: &[u8],
    layout: &TextLayout,
    first_line: usize,
    max_rows: usize,
) -> Result<TextRows, TextError> {
    let end = text.len();
    // at most one row per line (the last may lack its line end): reserved at once
    let guess = (memchr::memchr_iter(b'\n', text).count() + 1).min(max_rows);
    let mut sink = Sink {
        floats: Vec::with_capacity(guess * layout.n_float),
        ints: Vec::with_capacity(guess * layout.n_int),
        texts: vec![Vec::with_capacity(guess); layout.n_text],
    };
    // what a line may hold that needs a look at each line, found once for the chunk
    let ascii = text.is_ascii();
    let marks = memchr::memchr2(b'#', b'\r', text).is_some();
    let (mut pos, mut lines, mut rows) = (0usize, 0usize, 0usize);
    while pos < end && rows < max_rows {
        let line_end = memchr::memchr(b'\n', &text[pos..end]).map_or(end, |i| pos + i);
        let raw = &text[pos..line_end];
        let line_no = first_line + lines;
        if !ascii && !raw.is_ascii() {
            if let Err(e) = std::str::from_utf8(raw) {
                return Err(TextError {
                    line: line_no,
                    offset: Some(pos + e.valid_up_to()),
                    message: "is not UTF-8 text (binary or corrupt data)".into(),
                });
            }
        }
        let data = if marks { data_part(raw) } else { raw };
        if !data.trim_ascii().is_empty() {
            layout
                .parse_line(data, &mut sink)
                .map_err(|message| TextError {
                    line: line_no,
                    offset: None,
                    message,
                })?;
            rows += 1;
        }
        lines += 1;
        pos = (line_end + 1).min(end);
    }
    let floats = Array2::from_shape_vec((rows, layout.n_float), sink.floats)
        .expect("one float per float field per row");
    let ints = Array2::from_shape_vec((rows, layout.n_int), sink.ints)
        .expect("one int per int field per row");
    Ok(TextRows {
        floats,
        ints,
        texts: sink.texts,
        consumed: pos,
        lines,
    })
}
