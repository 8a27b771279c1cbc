//! Bindings of `imukit_core::text`: chunks of delimited text parsed into arrays,
//! columns formatted into text.

use imukit_core::text::{
    format_bound, format_rows, format_rows_into, parse_rows, Column, FieldKind, FloatStyle,
    TextLayout, TextRows,
};
use ndarray::{Array1, Axis};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyReadwriteArray1,
};
use pyo3::create_exception;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyBytes;

use crate::convert::value_error;

create_exception!(
    _core,
    TextError,
    PyValueError,
    "A chunk of text cannot be read: args are (message, line, offset or None)."
);

fn delimiter_byte(delimiter: Option<&str>) -> PyResult<Option<u8>> {
    match delimiter {
        None => Ok(None),
        Some(d) if d.len() == 1 && d.is_ascii() => Ok(Some(d.as_bytes()[0])),
        Some(d) => Err(PyValueError::new_err(format!(
            "the delimiter must be one ASCII character; got {d:?}"
        ))),
    }
}

/// The layout every row shares: one kind per field ("float", "int", "text",
/// "skip"), the field names for messages, the delimiter (None: whitespace).
#[pyclass(module = "imukit._core", name = "TextLayout", frozen)]
pub struct PyTextLayout {
    inner: TextLayout,
}

#[pymethods]
impl PyTextLayout {
    #[new]
    #[pyo3(signature = (kinds, names, delimiter=None))]
    fn new(kinds: Vec<String>, names: Vec<String>, delimiter: Option<&str>) -> PyResult<Self> {
        let kinds = kinds
            .iter()
            .map(|k| match k.as_str() {
                "float" => Ok(FieldKind::Float),
                "int" => Ok(FieldKind::Int),
                "text" => Ok(FieldKind::Text),
                "skip" => Ok(FieldKind::Skip),
                other => Err(PyValueError::new_err(format!(
                    "field kind {other:?}: use float, int, text or skip"
                ))),
            })
            .collect::<PyResult<Vec<_>>>()?;
        let inner =
            TextLayout::new(delimiter_byte(delimiter)?, kinds, names).map_err(value_error)?;
        Ok(PyTextLayout { inner })
    }

    /// Fields per row.
    #[getter]
    fn n_fields(&self) -> usize {
        self.inner.n_fields()
    }
}

/// The rows parsed from one chunk.
#[pyclass(module = "imukit._core", name = "TextRows", frozen, get_all)]
pub struct PyTextRows {
    /// (rows, float fields) float64, in field order.
    floats: Py<PyArray2<f64>>,
    /// (rows, int fields) int64, in field order.
    ints: Py<PyArray2<i64>>,
    /// One list of `rows` strings per text field.
    texts: Vec<Vec<String>>,
    /// Rows parsed.
    rows: usize,
    /// Bytes consumed (whole lines; the partial last line too when at_end).
    consumed: usize,
    /// Lines consumed, comments and blank lines included.
    lines: usize,
}

/// Parse at most `max_rows` rows of `data` (bytes, or a contiguous uint8 array: a
/// buffer the caller reads into and reuses); unless `at_end`, the bytes after the
/// last line break are left for the next chunk (`consumed` says where).
/// Raises TextError(message, line, offset) for a malformed row.
#[pyfunction]
fn parse_text(
    py: Python<'_>,
    data: &Bound<'_, PyAny>,
    layout: &PyTextLayout,
    first_line: usize,
    max_rows: usize,
    at_end: bool,
) -> PyResult<PyTextRows> {
    let lay = &layout.inner;
    let array;
    let bytes: &[u8] = if let Ok(b) = data.cast::<PyBytes>() {
        b.as_bytes()
    } else if let Ok(a) = data.extract::<PyReadonlyArray1<'_, u8>>() {
        array = a;
        array
            .as_slice()
            .map_err(|_| PyValueError::new_err("data must be a contiguous uint8 array"))?
    } else {
        return Err(PyValueError::new_err(
            "data must be bytes or a contiguous uint8 array",
        ));
    };
    let r: TextRows = py
        .detach(|| parse_rows(bytes, lay, first_line, max_rows, at_end))
        .map_err(|e| TextError::new_err((e.message, e.line, e.offset)))?;
    let rows = r.rows();
    Ok(PyTextRows {
        floats: r.floats.into_pyarray(py).unbind(),
        ints: r.ints.into_pyarray(py).unbind(),
        texts: r.texts,
        rows,
        consumed: r.consumed,
        lines: r.lines,
    })
}

enum Held<'py> {
    F1(PyReadonlyArray1<'py, f64>),
    F2(PyReadonlyArray2<'py, f64>),
    I1(PyReadonlyArray1<'py, i64>),
    Text(Vec<String>),
}

fn style_of(precision: Option<u8>) -> PyResult<FloatStyle> {
    match precision {
        None | Some(17..) => Ok(FloatStyle::Shortest),
        Some(0) => Err(PyValueError::new_err("precision must be >= 1")),
        Some(p) => Ok(FloatStyle::Significant(p)),
    }
}

/// The arrays and strings of `columns`, held (borrowed from numpy) while the core
/// reads them.
fn hold<'py>(columns: &[Bound<'py, PyAny>]) -> PyResult<Vec<Held<'py>>> {
    let mut held = Vec::with_capacity(columns.len());
    for (k, c) in columns.iter().enumerate() {
        held.push(if let Ok(a) = c.extract::<PyReadonlyArray1<f64>>() {
            Held::F1(a)
        } else if let Ok(a) = c.extract::<PyReadonlyArray2<f64>>() {
            Held::F2(a)
        } else if let Ok(a) = c.extract::<PyReadonlyArray1<i64>>() {
            Held::I1(a)
        } else if let Ok(s) = c.extract::<Vec<String>>() {
            Held::Text(s)
        } else {
            return Err(PyValueError::new_err(format!(
                "column {}: want a float64 (K,) or (K, N) array, an int64 (K,) array or a \
                 list of str",
                k + 1
            )));
        });
    }
    Ok(held)
}

/// The core's columns over `held` (a 2-D array gives one column per array column).
fn columns_of<'a>(held: &'a [Held<'_>]) -> Vec<Column<'a>> {
    let mut cols: Vec<Column<'_>> = Vec::new();
    for h in held {
        match h {
            Held::F1(a) => cols.push(Column::Float(a.as_array())),
            Held::F2(a) => {
                for j in 0..a.as_array().ncols() {
                    cols.push(Column::Float(a.as_array().index_axis_move(Axis(1), j)));
                }
            }
            Held::I1(a) => cols.push(Column::Int(a.as_array())),
            Held::Text(s) => cols.push(Column::Text(s)),
        }
    }
    cols
}

/// Rows of text from `columns`: 1-D float64 or int64 arrays, 2-D float64 arrays
/// (one field per array column) or lists of str, any memory layout; floats as
/// the shortest round-trip text (or `precision` significant digits, as `%.Ng`).
/// Returns the UTF-8 bytes as a (n,) uint8 array (the core's buffer, not copied:
/// `file.write` takes it as it is).
#[pyfunction]
#[pyo3(signature = (columns, delimiter=",", precision=None))]
fn format_text<'py>(
    py: Python<'py>,
    columns: Vec<Bound<'py, PyAny>>,
    delimiter: &str,
    precision: Option<u8>,
) -> PyResult<Bound<'py, PyArray1<u8>>> {
    let d = delimiter_byte(Some(delimiter))?.expect("a delimiter was given");
    let style = style_of(precision)?;
    let held = hold(&columns)?;
    let cols = columns_of(&held);
    let mut out = Vec::new();
    py.detach(|| format_rows(&cols, d, style, &mut out))
        .map_err(value_error)?;
    Ok(Array1::from_vec(out).into_pyarray(py))
}

/// The most bytes `format_text_into` writes for `columns` (as `format_text` takes
/// them): the room to leave in its buffer.
#[pyfunction]
fn format_text_bound(columns: Vec<Bound<'_, PyAny>>) -> PyResult<usize> {
    let held = hold(&columns)?;
    Ok(format_bound(&columns_of(&held)))
}

/// The rows `format_text` would return, written into the contiguous uint8 array
/// `out` from index `start` (a buffer the caller reuses: no allocation, and it may
/// be aligned as direct I/O wants); returns the index just after the last byte.
/// `out[start:]` must hold `format_text_bound(columns)` bytes.
#[pyfunction]
#[pyo3(signature = (columns, out, start=0, delimiter=",", precision=None))]
fn format_text_into<'py>(
    py: Python<'py>,
    columns: Vec<Bound<'py, PyAny>>,
    mut out: PyReadwriteArray1<'py, u8>,
    start: usize,
    delimiter: &str,
    precision: Option<u8>,
) -> PyResult<usize> {
    let d = delimiter_byte(Some(delimiter))?.expect("a delimiter was given");
    let style = style_of(precision)?;
    let held = hold(&columns)?;
    let cols = columns_of(&held);
    let buf = out
        .as_slice_mut()
        .map_err(|_| PyValueError::new_err("out must be a contiguous uint8 array"))?;
    let Some(room) = buf.get_mut(start..) else {
        return Err(PyValueError::new_err(format!(
            "start {start} is past the end of out ({} bytes)",
            buf.len()
        )));
    };
    let written = py
        .detach(|| format_rows_into(&cols, d, style, room))
        .map_err(value_error)?;
    Ok(start + written)
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("TextError", m.py().get_type::<TextError>())?;
    m.add_class::<PyTextLayout>()?;
    m.add_class::<PyTextRows>()?;
    m.add_function(wrap_pyfunction!(parse_text, m)?)?;
    m.add_function(wrap_pyfunction!(format_text, m)?)?;
    m.add_function(wrap_pyfunction!(format_text_bound, m)?)?;
    m.add_function(wrap_pyfunction!(format_text_into, m)?)?;
    Ok(())
}
