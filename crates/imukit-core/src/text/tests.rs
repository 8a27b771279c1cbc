//! Parsing and formatting of delimited text: round trips, chunk boundaries, errors.

use ndarray::{Array1, ArrayView1};

use super::*;

fn layout(delim: Option<u8>, kinds: &str) -> TextLayout {
    let kinds: Vec<FieldKind> = kinds
        .chars()
        .map(|c| match c {
            'f' => FieldKind::Float,
            'i' => FieldKind::Int,
            's' => FieldKind::Text,
            _ => FieldKind::Skip,
        })
        .collect();
    let names = (0..kinds.len()).map(|k| format!("c{k}")).collect();
    TextLayout::new(delim, kinds, names).unwrap()
}

/// A deterministic stream of float64 bit patterns of every magnitude (xorshift).
fn floats(n: usize) -> Vec<f64> {
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut out = Vec::with_capacity(n);
    while out.len() < n {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        let v = f64::from_bits(s);
        if v.is_finite() {
            out.push(v);
        }
    }
    out.extend([
        0.0,
        -0.0,
        0.02984,
        1e-300,
        5e-324,
        f64::MAX,
        1e16,
        123456789.0,
    ]);
    out
}

#[test]
fn shortest_text_reads_back_bit_for_bit() {
    let v = floats(20_000);
    let t: Vec<i64> = (0..v.len() as i64)
        .map(|k| 1_403_636_579_758_555_392 + k * 5_000_000)
        .collect();
    let (va, ta) = (Array1::from(v.clone()), Array1::from(t.clone()));
    let mut out = Vec::new();
    let cols = [Column::Int(ta.view()), Column::Float(va.view())];
    let rows = format_rows(&cols, b',', FloatStyle::Shortest, &mut out).unwrap();
    assert_eq!(rows, v.len());
    let back = parse_rows(&out, &layout(Some(b','), "if"), 1, usize::MAX, true).unwrap();
    assert_eq!(back.rows(), v.len());
    assert_eq!(back.consumed, out.len());
    for (k, x) in v.iter().enumerate() {
        assert_eq!(back.floats[(k, 0)].to_bits(), x.to_bits(), "row {k}");
        assert_eq!(back.ints[(k, 0)], t[k]);
    }
    // the shortest text, not 17 digits
    let text = String::from_utf8(out).unwrap();
    assert!(text.contains(",0.02984\n"));
}

#[test]
fn threaded_blocks_join_in_row_order() {
    // enough rows for several formatting threads: the text is the row-by-row text
    let n = 50_003;
    let v: Vec<f64> = (0..n).map(|k| k as f64 * 0.001).collect();
    let a = Array1::from(v.clone());
    let mut out = Vec::new();
    format_rows(
        &[Column::Float(a.view())],
        b',',
        FloatStyle::Shortest,
        &mut out,
    )
    .unwrap();
    let mut want = Vec::new();
    for x in &v {
        let one = Array1::from(vec![*x]);
        format_rows(
            &[Column::Float(one.view())],
            b',',
            FloatStyle::Shortest,
            &mut want,
        )
        .unwrap();
    }
    assert_eq!(out, want);
}

#[test]
fn shortest_text_is_spelt_as_python_repr() {
    let cases = [
        (7.062429592291545e-05, "7.062429592291545e-05"),
        (-1e-5, "-1e-05"),
        (0.0001, "0.0001"),
        (1.5e-7, "1.5e-07"),
        (1e16, "1e+16"),
        (1e15, "1000000000000000.0"),
        (-1.2345678901234567e-100, "-1.2345678901234567e-100"),
        (2037.0, "2037.0"),
        (5e-324, "5e-324"),
    ];
    for (v, want) in cases {
        let a = Array1::from(vec![v]);
        let mut out = Vec::new();
        format_rows(
            &[Column::Float(a.view())],
            b',',
            FloatStyle::Shortest,
            &mut out,
        )
        .unwrap();
        assert_eq!(String::from_utf8(out).unwrap(), format!("{want}\n"));
    }
}

#[test]
fn significant_digits_follow_c_g_format() {
    let cases = [
        (0.02984, 3, "0.0298"),
        (123456.0, 3, "1.23e+05"),
        (0.0001234, 2, "0.00012"),
        (0.00001234, 2, "1.2e-05"),
        (9.9999995, 6, "10"),
        (1.5, 6, "1.5"),
        (-0.0, 6, "-0"),
        (100.0, 3, "100"),
        (1000.0, 3, "1e+03"),
        (1e300, 17, "1.0000000000000001e+300"),
    ];
    for (v, d, want) in cases {
        let a = Array1::from(vec![v]);
        let mut out = Vec::new();
        format_rows(
            &[Column::Float(a.view())],
            b',',
            FloatStyle::Significant(d),
            &mut out,
        )
        .unwrap();
        assert_eq!(
            String::from_utf8(out).unwrap(),
            format!("{want}\n"),
            "{v} %.{d}g"
        );
    }
}

#[test]
fn non_finite_floats_and_text_round_trip() {
    let a = Array1::from(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY]);
    let s = vec!["c0".to_string(), "label two".to_string(), "é".to_string()];
    let mut out = Vec::new();
    format_rows(
        &[Column::Float(a.view()), Column::Text(&s)],
        b',',
        FloatStyle::Shortest,
        &mut out,
    )
    .unwrap();
    assert_eq!(out, "nan,c0\ninf,label two\n-inf,é\n".as_bytes());
    let back = parse_rows(&out, &layout(Some(b','), "fs"), 1, 10, true).unwrap();
    assert!(back.floats[(0, 0)].is_nan());
    assert_eq!(back.floats[(1, 0)], f64::INFINITY);
    assert_eq!(back.floats[(2, 0)], f64::NEG_INFINITY);
    assert_eq!(back.texts[0], s);
}

#[test]
fn chunks_that_end_anywhere_give_the_whole() {
    let text = b"# head\n1,2,3\n\n4,5,6 # note\r\n7,8,9\n10,11,12";
    let lay = layout(Some(b','), "fif");
    let whole = parse_rows(text, &lay, 1, usize::MAX, true).unwrap();
    assert_eq!(whole.rows(), 4);
    assert_eq!(whole.lines, 6);
    for cut in 0..text.len() {
        // split anywhere: the first call leaves its partial line, the second resumes there
        let a = parse_rows(&text[..cut], &lay, 1, usize::MAX, false).unwrap();
        let rest = &text[a.consumed..];
        let b = parse_rows(rest, &lay, 1 + a.lines, usize::MAX, true).unwrap();
        let mut f: Vec<f64> = a.floats.iter().copied().collect();
        f.extend(b.floats.iter().copied());
        assert_eq!(
            f,
            whole.floats.iter().copied().collect::<Vec<_>>(),
            "cut {cut}"
        );
        assert_eq!(a.rows() + b.rows(), 4);
        assert_eq!(a.lines + b.lines, whole.lines);
    }
    // at most max_rows rows, resuming after them
    let first = parse_rows(text, &lay, 1, 2, true).unwrap();
    assert_eq!(first.rows(), 2);
    let next = parse_rows(&text[first.consumed..], &lay, 1 + first.lines, 9, true).unwrap();
    assert_eq!(next.ints.column(0).to_vec(), vec![8, 11]);
}

#[test]
fn whitespace_delimited_rows() {
    let text = b"  1\t 2.5   x\n3 4e1 y \n";
    let r = parse_rows(text, &layout(None, "ifs"), 1, 10, false).unwrap();
    assert_eq!(r.ints.column(0).to_vec(), vec![1, 3]);
    assert_eq!(r.floats.column(0).to_vec(), vec![2.5, 40.0]);
    assert_eq!(r.texts[0], vec!["x", "y"]);
}

fn error(text: &[u8], kinds: &str, first_line: usize) -> TextError {
    parse_rows(
        text,
        &layout(Some(b','), kinds),
        first_line,
        usize::MAX,
        true,
    )
    .unwrap_err()
}

#[test]
fn malformed_rows_are_named_by_line_and_column() {
    let e = error(b"1,2,3\n1,x,3\n", "fff", 10);
    assert_eq!((e.line, e.offset), (11, None));
    assert_eq!(e.message, "column 'c1': 'x' is not a number");
    let short = error(b"1,2,3\n\n1,2\n", "fff", 1);
    assert_eq!(short.line, 3);
    assert_eq!(short.message, "expected 3 fields, found 2 (truncated?)");
    let long = error(b"1,2,3\n1,2,3,4\n", "fff", 1);
    assert_eq!(long.line, 2);
    assert_eq!(
        long.message,
        "expected 3 fields (as in the header), found 4"
    );
    // a field count is said before a bad number on the same line (a truncated "1e")
    assert!(error(b"1,1e\n", "fff", 1)
        .message
        .starts_with("expected 3 fields"));
    assert_eq!(
        error(b"1.5,2\n", "if", 1).message,
        "column 'c0': '1.5' is not an integer like the rows before it"
    );
    assert_eq!(
        error(b"99999999999999999999,2\n", "if", 1).message,
        "column 'c0': '99999999999999999999' does not fit a 64-bit integer"
    );
    assert_eq!(
        error(b",2\n", "ff", 1).message,
        "column 'c0': '' is not a number"
    );
    let bin = error(b"1,2\n3,\xff4\n", "ff", 1);
    assert_eq!((bin.line, bin.offset), (2, Some(6)));
    assert!(bin.message.contains("not UTF-8"));
}

#[test]
fn integer_extremes_are_exact() {
    let r = parse_rows(
        b"-9223372036854775808\n9223372036854775807\n+5\n",
        &layout(None, "i"),
        1,
        9,
        true,
    )
    .unwrap();
    assert_eq!(r.ints.column(0).to_vec(), vec![i64::MIN, i64::MAX, 5]);
}

#[test]
fn format_refuses_what_would_shift_fields() {
    let a = Array1::from(vec![1.0, 2.0]);
    let b: Vec<f64> = vec![1.0];
    let s = vec!["a,b".to_string(), "c".to_string()];
    let mut out = Vec::new();
    let cols = [Column::Float(a.view()), Column::Float(ArrayView1::from(&b))];
    assert!(format_rows(&cols, b',', FloatStyle::Shortest, &mut out).is_err());
    let cols = [Column::Float(a.view()), Column::Text(&s)];
    assert!(format_rows(&cols, b',', FloatStyle::Shortest, &mut out).is_err());
    assert!(format_rows(&[], b',', FloatStyle::Shortest, &mut out).is_err());
    assert!(TextLayout::new(Some(b'#'), vec![FieldKind::Float], vec!["a".into()]).is_err());
}

/// A large text (several parallel parts) with comments and blank lines among the rows.
fn big_text(lines: usize) -> Vec<u8> {
    let mut text = Vec::new();
    for k in 0..lines {
        match k % 997 {
            5 => text.extend_from_slice(b"# a comment line\n"),
            9 => text.extend_from_slice(b"\n"),
            _ => text.extend_from_slice(format!("{k},{},label{k}\n", k as f64 * 0.37).as_bytes()),
        }
    }
    text
}

/// The same text parsed in small chunks (each below the parallel size), joined.
fn in_small_chunks(text: &[u8], lay: &TextLayout, max_rows: usize) -> (Vec<f64>, usize, usize) {
    let (mut floats, mut pos, mut lines) = (Vec::new(), 0, 0);
    while pos < text.len() && floats.len() < max_rows {
        let piece = &text[pos..(pos + 50_000).min(text.len())];
        let at_end = pos + piece.len() == text.len();
        let r = parse_rows(piece, lay, 1 + lines, max_rows - floats.len(), at_end).unwrap();
        floats.extend(r.floats.iter());
        pos += r.consumed;
        lines += r.lines;
    }
    (floats, pos, lines)
}

#[test]
fn parallel_parts_equal_the_sequential_parse() {
    let text = big_text(120_000);
    assert!(text.len() > 2_000_000);
    let lay = layout(Some(b','), "ifs");
    for max_rows in [usize::MAX, 70_000, 119_000] {
        let whole = parse_rows(&text, &lay, 1, max_rows, true).unwrap();
        let (floats, consumed, lines) = in_small_chunks(&text, &lay, max_rows);
        assert_eq!(whole.floats.iter().copied().collect::<Vec<_>>(), floats);
        assert_eq!(
            (whole.consumed, whole.lines),
            (consumed, lines),
            "{max_rows}"
        );
        assert_eq!(whole.texts[0].len(), whole.rows());
        let k = whole.ints[(whole.rows() - 1, 0)] as usize;
        assert_eq!(whole.texts[0][whole.rows() - 1], format!("label{k}"));
    }
}

#[test]
fn parallel_parts_name_the_first_bad_line_of_the_file() {
    let mut text = big_text(120_000);
    let line_start = |text: &[u8], n: usize| -> usize {
        memchr::memchr_iter(b'\n', text).nth(n - 2).unwrap() + 1
    };
    // a bad number on line 100000 and a bad byte on line 110000: the first is named
    let at = line_start(&text, 100_000);
    text.splice(at..at, b"x".iter().copied());
    let at2 = line_start(&text, 110_000);
    text.splice(at2..at2, [0xffu8]);
    let e = parse_rows(&text, &layout(Some(b','), "ifs"), 3, usize::MAX, true).unwrap_err();
    assert_eq!(e.line, 100_002);
    assert!(
        e.message.contains("column 'c0': 'x99999' is not a number"),
        "{}",
        e.message
    );
    text.remove(at);
    let e = parse_rows(&text, &layout(Some(b','), "ifs"), 1, usize::MAX, true).unwrap_err();
    assert_eq!((e.line, e.offset), (110_000, Some(at2 - 1)));
}
