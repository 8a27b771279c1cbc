"""The canonical calibration file: JSON, ``"format": "imukit.calibration"``, version 1.

Every imukit feature that keeps a calibration reads and writes this file. Layout
(keys marked * are required in version 1, the others optional)::

    {
      "format": "imukit.calibration",                          *
      "version": 1,                                            *
      "model": {                                               *
        "equation": "z_out = M z_in + b",                      *  (raw from true)
        "direction": "raw from true", "words": ..., "apply": ..., "parameter_order": ...
      },
      "accelerometer": KIND, "gyroscope": KIND,                (at least one of them)
      "gyroscope_g_sensitivity": {"S", "covariance", "input_unit", "output_unit", "equation"},
      "noise": {...},            free-form JSON object (noise terms, Allan fits)
      "body_frame": {...},       free-form JSON object (convention, notes)
      "created": "...", "imukit_version": "..."
    }

    KIND = {
      "M"*: (N, 3), "b"*: (N,), "covariance"*: (4N, 4N) or null, "std_M", "std_b",
      "input_unit"*, "output_unit"*, "frame"*, "sigma"*: (N,) or null, "sigma_given",
      "sensor_terms": [ {term: value, term_std: value}, ... one per sensor ] or null,
      "quality"*: {"residual_rms", "dof", "condition_number", "n_rows", "downweighted"},
      "residuals": (K, N) or null (left out for large K),
      "provenance"*: {"method"*, "time"*, "imukit_version"*, "input_sha256"*, "source",
                      "method_info"}
    }

Numbers are written with Python's shortest round-trip representation, so a
save/load cycle returns every number bit for bit. ``null`` stands for a value
that could not be estimated (e.g. the covariance with zero degrees of freedom);
NaN and infinity are never written and are refused on load.

Temperature terms (issue 12) live in a top-level ``"temperature"`` block
(:mod:`imukit.thermal.record`); a file holding them is written as version 2 with
``"requires": ["temperature"]``, so a version-1 reader refuses it rather than
apply the constant part alone. Files without temperature terms stay version 1.

Compatibility: a version-1 reader ignores keys it does not know (later issues
add optional blocks without a version bump; unknown top-level blocks are kept
in :attr:`ImuCalibration.extra` and written back). A file of a higher version
is refused with a message to upgrade.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from os import PathLike
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.calibrate.result import (
    KINDS,
    Calibration,
    GSensitivity,
    Provenance,
    now_utc,
)
from imukit.calibrate.sensor_terms import TERM_NAMES, SensorTerms
from imukit.io.atomic import atomic_text
from imukit.io.json_file import find_nonfinite, read_json

if TYPE_CHECKING:
    from imukit.thermal.record import ThermalRecord

FORMAT = "imukit.calibration"
VERSION = 1
THERMAL_VERSION = 2
"""Version of files holding temperature terms (``requires: ["temperature"]``)."""
KNOWN_REQUIREMENTS = frozenset({"temperature"})
EQUATION = "z_out = M z_in + b"
G_SENSITIVITY_EQUATION = "raw_g = M_g w + S_g a + b_g"
MAX_STORED_RESIDUALS = 100_000
"""Residual tables with more numbers than this are not written (only their RMS)."""

UNKNOWN_ORIENTATION_NOTE = (
    "Calibrated without known orientations: the body frame is defined by the sensor "
    "axes themselves (unknown orientations make 3 rotations unobservable), so M is "
    "determined up to a rotation fixed by convention."
)
"""Body-frame note for calibrations from unknown orientations (``body_frame`` block)."""

MODEL_BLOCK: dict[str, str] = {
    "equation": EQUATION,
    "direction": "raw from true",
    "words": (
        "The N raw sensor outputs z_out are the N x 3 scale-factor-and-misalignment "
        "matrix M times the true 3-vector input z_in (specific force or angular rate, "
        "in the stated frame and input unit), plus the N biases b (output unit)."
    ),
    "apply": (
        "Compensation: z_in = pinv(M) (z_out - b), pinv the Moore-Penrose pseudo-inverse. "
        "When sensor_terms are present, first invert each sensor's terms on its output "
        "(y = w + asymmetry/2 |w| + k2 w^2 + k3 w^3 + b_i with w the dead-zoned linear "
        "response (M z_in)_i), then apply pinv(M) to the linear responses."
    ),
    "parameter_order": (
        "covariance is over theta = [m_11, m_12, m_13, b_1, m_21, ..., m_N3, b_N], "
        "sensor by sensor; m_ij is row i, column j of M (1-based)."
    ),
}


class CalibrationFileError(ValueError):
    """A calibration file is malformed, of another format, or of a future version."""


@dataclass(frozen=True, eq=False)
class ImuCalibration:
    """Everything one calibration file holds.

    Parameters
    ----------
    accelerometer, gyroscope
        :class:`imukit.calibrate.Calibration` of each kind present (at least one).
    gyro_g_sensitivity
        :class:`imukit.calibrate.result.GSensitivity`, the S_g of
        ``raw_g = M_g w + S_g a + b_g``, when estimated.
    noise
        Noise characterisation, a JSON-compatible mapping (finite numbers only).
    body_frame
        Body-frame convention and notes, a JSON-compatible mapping (e.g.
        ``{"note": UNKNOWN_ORIENTATION_NOTE}``).
    extra
        Unknown top-level blocks of a file read (kept and written back).
    temperature
        Temperature models by kind (:class:`imukit.thermal.record.ThermalRecord`),
        or None: the constant calibration holds at every temperature.
    """

    accelerometer: Calibration | None = None
    gyroscope: Calibration | None = None
    gyro_g_sensitivity: GSensitivity | None = None
    noise: Mapping[str, Any] | None = None
    body_frame: Mapping[str, Any] | None = None
    extra: Mapping[str, Any] = field(default_factory=dict)
    temperature: Mapping[str, ThermalRecord] | None = None

    def __post_init__(self) -> None:
        if self.accelerometer is None and self.gyroscope is None:
            raise ValueError("an ImuCalibration needs an accelerometer or a gyroscope calibration")
        for kind in KINDS:
            cal = getattr(self, kind)
            if cal is not None and (not isinstance(cal, Calibration) or cal.kind != kind):
                raise ValueError(f"{kind} must be a Calibration of kind {kind!r}")
        for name in ("noise", "body_frame"):
            value = getattr(self, name)
            if value is not None:
                if not isinstance(value, Mapping):
                    raise ValueError(f"{name} must be a mapping (a JSON object)")
                _check_json(dict(value), name)
        _check_json(dict(self.extra), "extra")
        if self.temperature is not None:
            from imukit.thermal.record import ThermalRecord

            for kind, rec in self.temperature.items():
                if not isinstance(rec, ThermalRecord) or rec.model.kind != kind:
                    raise ValueError(f"temperature[{kind!r}] must be a ThermalRecord of {kind!r}")

    def __getitem__(self, kind: str) -> Calibration:
        """The calibration of ``kind``; KeyError naming what the file holds."""
        cal = getattr(self, kind, None) if kind in KINDS else None
        if cal is None:
            raise KeyError(f"no {kind} calibration here; it holds {self.kinds}")
        assert isinstance(cal, Calibration)
        return cal

    @property
    def kinds(self) -> tuple[str, ...]:
        """The sensor kinds present."""
        return tuple(k for k in KINDS if getattr(self, k) is not None)

    def to_dict(self) -> dict[str, Any]:
        """The file's JSON object."""
        out: dict[str, Any] = {"format": FORMAT, "version": VERSION, "model": dict(MODEL_BLOCK)}
        for kind in self.kinds:
            out[kind] = _kind_to_dict(self[kind])
        if self.gyro_g_sensitivity is not None:
            g = self.gyro_g_sensitivity
            out["gyroscope_g_sensitivity"] = {
                "equation": G_SENSITIVITY_EQUATION,
                "S": g.S.tolist(),
                "covariance": _nullable(g.covariance),
                "input_unit": g.input_unit,
                "output_unit": g.output_unit,
            }
        if self.noise is not None:
            out["noise"] = dict(self.noise)
        if self.body_frame is not None:
            out["body_frame"] = dict(self.body_frame)
        from imukit import __version__

        out["created"] = now_utc()
        out["imukit_version"] = __version__
        if self.temperature:
            from imukit.thermal.record import BLOCK, block_to_dict

            out["version"] = THERMAL_VERSION
            out["requires"] = [BLOCK]
            out[BLOCK] = block_to_dict(self.temperature)
        for key, value in self.extra.items():
            out.setdefault(key, value)
        return out

    def save(self, path: str | PathLike[str]) -> None:
        """Write the file atomically (temporary file beside ``path``, then rename)."""
        write_text_atomic(path, dumps(self.to_dict()) + "\n")

    @classmethod
    def from_dict(cls, data: Any) -> ImuCalibration:
        """Validate a parsed file and build the calibration; CalibrationFileError if bad."""
        return _from_dict(data)


_STRICT = json.JSONEncoder(allow_nan=False)
"""``json.dumps(..., allow_nan=False)`` without building an encoder per call (the store
writes thousands of files a second)."""


def dumps(value: Any, indent: str = "") -> str:
    """JSON text with objects indented and every list of scalars on one line.

    Floats are written by ``json`` with Python's shortest round-trip repr (exact);
    NaN and infinity raise ValueError.
    """
    if isinstance(value, dict):
        if not value:
            return "{}"
        inner = indent + "  "
        items = [f"{inner}{json.dumps(k)}: {dumps(v, inner)}" for k, v in value.items()]
        return "{\n" + ",\n".join(items) + "\n" + indent + "}"
    if isinstance(value, list | tuple):
        if all(not isinstance(v, dict | list | tuple) for v in value):
            return _STRICT.encode(list(value))
        inner = indent + "  "
        return "[\n" + ",\n".join(inner + dumps(v, inner) for v in value) + "\n" + indent + "]"
    return _STRICT.encode(value)


def write_text_atomic(path: str | PathLike[str], text: str) -> None:
    """Write ``text`` to ``path`` atomically (:func:`imukit.io.atomic.atomic_text`)."""
    with atomic_text(path) as fh:
        fh.write(text)


def load_calibration(path: str | PathLike[str]) -> ImuCalibration:
    """Read and validate a calibration file.

    Parameters
    ----------
    path
        A file written by :meth:`Calibration.save` / :meth:`ImuCalibration.save`.

    Returns
    -------
    ImuCalibration
        With ``.accelerometer`` and/or ``.gyroscope`` (:class:`Calibration`),
        and the optional blocks.

    Raises
    ------
    CalibrationFileError
        (a ValueError) for a file that is not JSON, of another format, of a
        future or unknown version, with a missing field, a wrongly shaped array or
        a non-finite number; the message names the field. OSError when the file
        cannot be read.
    """
    p = Path(path)
    data = read_json(p, what="calibration file", error=CalibrationFileError)
    try:
        return _from_dict(data)
    except CalibrationFileError as exc:
        raise CalibrationFileError(f"{p}: {exc}") from None


# Writing ------------------------------------------------------------------


def _nullable(a: FloatArray | None) -> Any:
    if a is None or not np.all(np.isfinite(a)):
        return None
    return a.tolist()


def _kind_to_dict(cal: Calibration) -> dict[str, Any]:
    terms = None
    if cal.sensor_terms is not None:
        terms = [
            {k: (v if math.isfinite(v) else None) for k, v in t.to_dict().items()}
            for t in cal.sensor_terms
        ]
    store_res = 0 < cal.residuals.size <= MAX_STORED_RESIDUALS and np.all(
        np.isfinite(cal.residuals)
    )
    unc = cal.uncertainty_known
    return {
        "M": cal.M.tolist(),
        "b": cal.b.tolist(),
        "covariance": cal.covariance.tolist() if unc else None,
        "std_M": cal.std_M.tolist() if unc else None,
        "std_b": cal.std_b.tolist() if unc else None,
        "input_unit": cal.input_unit,
        "output_unit": cal.output_unit,
        "frame": cal.frame,
        "sigma": _nullable(cal.sigma),
        "sigma_given": cal.sigma_given,
        "sensor_terms": terms,
        "quality": {
            "residual_rms": _nullable(cal.residual_rms),
            "dof": cal.dof,
            "condition_number": cal.condition_number
            if math.isfinite(cal.condition_number)
            else None,
            "n_rows": cal.n_rows,
            "downweighted": list(cal.downweighted),
        },
        "residuals": cal.residuals.tolist() if store_res else None,
        "provenance": {
            "method": cal.method,
            "time": cal.provenance.time,
            "imukit_version": cal.provenance.imukit_version,
            "input_sha256": cal.provenance.input_sha256,
            "source": cal.provenance.source,
            "method_info": dict(cal.provenance.method_info),
        },
    }


def _check_json(value: Any, where: str) -> None:
    """Refuse non-finite numbers and non-JSON types in a free-form block."""
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"{where} holds a non-finite number ({value})")
        return
    if isinstance(value, Mapping):
        for k, v in value.items():
            if not isinstance(k, str):
                raise ValueError(f"{where} has a non-string key {k!r}")
            _check_json(v, f"{where}.{k}")
        return
    if isinstance(value, list | tuple):
        for i, v in enumerate(value):
            _check_json(v, f"{where}[{i}]")
        return
    if isinstance(value, np.ndarray | np.generic):
        raise ValueError(f"{where} holds a numpy value: convert it with .tolist() first")
    raise ValueError(f"{where} holds a {type(value).__name__}, which JSON cannot store")


# Reading ------------------------------------------------------------------


def _get(block: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in block:
        raise CalibrationFileError(
            f"missing field '{where}.{key}'" if where else f"missing field '{key}'"
        )
    return block[key]


def _array(
    value: Any, where: str, shape: tuple[int, ...] | None, *, nullable: bool = False
) -> FloatArray | None:
    if value is None:
        if nullable:
            return None
        raise CalibrationFileError(f"'{where}' must not be null")
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationFileError(f"'{where}' must be an array of numbers") from None
    if any(isinstance(x, bool) for x in np.asarray(value, dtype=object).ravel()):
        raise CalibrationFileError(f"'{where}' must hold numbers, not true/false")
    if shape is not None and arr.shape != shape:
        raise CalibrationFileError(f"'{where}' must have shape {shape}; got {arr.shape}")
    return arr


def _string(block: Mapping[str, Any], key: str, where: str) -> str:
    v = _get(block, key, where)
    if not isinstance(v, str):
        raise CalibrationFileError(f"'{where}.{key}' must be a string")
    return v


def _from_dict(data: Any) -> ImuCalibration:
    if not isinstance(data, dict):
        raise CalibrationFileError("not a calibration file: the top level must be a JSON object")
    fmt = data.get("format")
    if fmt != FORMAT:
        raise CalibrationFileError(
            f"not an imukit calibration file: 'format' is {fmt!r}, expected {FORMAT!r}"
        )
    version = _get(data, "version", "")
    if isinstance(version, bool) or not isinstance(version, int):
        raise CalibrationFileError(f"'version' must be an integer; got {version!r}")
    requires = data.get("requires", [])
    if not isinstance(requires, list) or not all(isinstance(r, str) for r in requires):
        raise CalibrationFileError("'requires' must be a list of feature names")
    unknown = sorted(set(requires) - KNOWN_REQUIREMENTS)
    if unknown:
        raise CalibrationFileError(
            f"the file requires {unknown}, which this imukit does not know: upgrade imukit"
        )
    if version > (THERMAL_VERSION if requires else VERSION):
        raise CalibrationFileError(
            f"calibration file version {version} was written by a newer imukit; this imukit "
            f"reads version {VERSION}: upgrade imukit to read it"
        )
    if version < 1:
        raise CalibrationFileError(f"unknown calibration file version {version} (expected 1)")
    find_nonfinite(data, error=CalibrationFileError)
    model = _get(data, "model", "")
    if not isinstance(model, dict):
        raise CalibrationFileError("'model' must be a JSON object")
    eq = _get(model, "equation", "model")
    if eq != EQUATION:
        raise CalibrationFileError(
            f"'model.equation' is {eq!r}; version {VERSION} files hold {EQUATION!r} (raw from true)"
        )
    cals: dict[str, Calibration] = {}
    for kind in KINDS:
        if kind in data and data[kind] is not None:
            cals[kind] = _kind_from_dict(data[kind], kind)
    if not cals:
        raise CalibrationFileError(
            "the file holds no calibration: expected an 'accelerometer' or 'gyroscope' block"
        )
    gsens = None
    if data.get("gyroscope_g_sensitivity") is not None:
        block = data["gyroscope_g_sensitivity"]
        where = "gyroscope_g_sensitivity"
        if not isinstance(block, dict):
            raise CalibrationFileError(f"'{where}' must be a JSON object")
        s = _array(_get(block, "S", where), f"{where}.S", None)
        assert s is not None
        if s.ndim != 2 or s.shape[1] != 3:
            raise CalibrationFileError(f"'{where}.S' must be (N, 3); got {s.shape}")
        n3 = 3 * s.shape[0]
        cov = _array(block.get("covariance"), f"{where}.covariance", (n3, n3), nullable=True)
        gsens = GSensitivity(
            S=s,
            covariance=cov,
            input_unit=str(block.get("input_unit", "m/s^2")),
            output_unit=str(block.get("output_unit", "rad/s")),
        )
    optional: dict[str, Mapping[str, Any] | None] = {}
    for name in ("noise", "body_frame"):
        value = data.get(name)
        if value is not None and not isinstance(value, dict):
            raise CalibrationFileError(f"'{name}' must be a JSON object")
        optional[name] = value
    known = {
        "format",
        "version",
        "model",
        "created",
        "imukit_version",
        "gyroscope_g_sensitivity",
        "noise",
        "body_frame",
        "requires",
        *KINDS,
    }
    if "temperature" in requires:
        # Without "requires" a "temperature" key is an unknown block of a
        # version-1 file: kept in extra, as every unknown block is.
        known.add("temperature")
    extra = {k: v for k, v in data.items() if k not in known}
    temperature = None
    if "temperature" in requires:
        from imukit.thermal.record import ThermalFileError, block_from_dict

        try:
            temperature = block_from_dict(data.get("temperature"))
        except ThermalFileError as exc:
            raise CalibrationFileError(str(exc)) from None
    return ImuCalibration(
        accelerometer=cals.get("accelerometer"),
        gyroscope=cals.get("gyroscope"),
        gyro_g_sensitivity=gsens,
        noise=optional["noise"],
        body_frame=optional["body_frame"],
        extra=extra,
        temperature=temperature,
    )


def _kind_from_dict(block: Any, kind: str) -> Calibration:
    w = kind
    if not isinstance(block, dict):
        raise CalibrationFileError(f"'{w}' must be a JSON object")
    m = _array(_get(block, "M", w), f"{w}.M", None)
    assert m is not None
    if m.ndim != 2 or m.shape[1] != 3 or m.shape[0] < 1:
        raise CalibrationFileError(f"'{w}.M' must be (N, 3); got {m.shape}")
    n = m.shape[0]
    b = _array(_get(block, "b", w), f"{w}.b", (n,))
    assert b is not None
    cov = _array(_get(block, "covariance", w), f"{w}.covariance", (4 * n, 4 * n), nullable=True)
    if cov is None:
        cov = np.full((4 * n, 4 * n), math.nan)
    elif block.get("std_M") is not None:
        # std is redundant with the covariance: a hand edit of one but not the other is an error.
        std_m = _array(block["std_M"], f"{w}.std_M", (n, 3))
        assert std_m is not None
        std_diag = np.sqrt(np.clip(np.diag(cov), 0, None)).reshape(n, 4)[:, :3]
        if not np.allclose(std_m, std_diag, rtol=1e-9, atol=0.0):
            raise CalibrationFileError(f"'{w}.std_M' does not match the covariance diagonal")
    sigma = _array(_get(block, "sigma", w), f"{w}.sigma", (n,), nullable=True)
    quality = _get(block, "quality", w)
    if not isinstance(quality, dict):
        raise CalibrationFileError(f"'{w}.quality' must be a JSON object")
    dof = _get(quality, "dof", f"{w}.quality")
    if isinstance(dof, bool) or not isinstance(dof, int):
        raise CalibrationFileError(f"'{w}.quality.dof' must be an integer")
    cond = _get(quality, "condition_number", f"{w}.quality")
    if cond is not None and (isinstance(cond, bool) or not isinstance(cond, int | float)):
        raise CalibrationFileError(f"'{w}.quality.condition_number' must be a number")
    rms = _array(quality.get("residual_rms"), f"{w}.quality.residual_rms", (n,), nullable=True)
    res = _array(block.get("residuals"), f"{w}.residuals", None, nullable=True)
    if res is None or res.size == 0:
        res = np.zeros((0, n))
    elif res.ndim != 2 or res.shape[1] != n:
        raise CalibrationFileError(f"'{w}.residuals' must be (K, {n}); got {res.shape}")
    prov = _get(block, "provenance", w)
    if not isinstance(prov, dict):
        raise CalibrationFileError(f"'{w}.provenance' must be a JSON object")
    pw = f"{w}.provenance"
    method_info = prov.get("method_info", {})
    if not isinstance(method_info, dict):
        raise CalibrationFileError(f"'{pw}.method_info' must be a JSON object")
    provenance = Provenance(
        time=_string(prov, "time", pw),
        imukit_version=_string(prov, "imukit_version", pw) or "unknown",
        input_sha256=_string(prov, "input_sha256", pw),
        source=str(prov.get("source", "")),
        method_info=method_info,
    )
    terms = None
    if block.get("sensor_terms") is not None:
        raw_terms = block["sensor_terms"]
        if not isinstance(raw_terms, list) or len(raw_terms) != n:
            raise CalibrationFileError(f"'{w}.sensor_terms' must be a list of {n} objects")
        parsed = []
        for i, t in enumerate(raw_terms):
            if not isinstance(t, dict):
                raise CalibrationFileError(f"'{w}.sensor_terms[{i}]' must be a JSON object")
            vals = {k: (math.nan if v is None and k.endswith("_std") else v) for k, v in t.items()}
            try:
                parsed.append(SensorTerms.from_dict(vals))
            except (TypeError, ValueError) as exc:
                raise CalibrationFileError(f"'{w}.sensor_terms[{i}]': {exc}") from None
        terms = tuple(parsed)
    downweighted = quality.get("downweighted", [])
    if not isinstance(downweighted, list):
        raise CalibrationFileError(f"'{w}.quality.downweighted' must be a list")
    n_rows = quality.get("n_rows", -1)
    if isinstance(n_rows, bool) or not isinstance(n_rows, int):
        raise CalibrationFileError(f"'{w}.quality.n_rows' must be an integer")
    try:
        return Calibration(
            M=m,
            b=b,
            covariance=cov,
            residuals=res,
            sigma=np.full(n, math.nan) if sigma is None else sigma,
            dof=dof,
            condition_number=math.nan if cond is None else float(cond),
            kind=kind,  # type: ignore[arg-type]
            input_unit=_string(block, "input_unit", w),
            output_unit=_string(block, "output_unit", w),
            frame=_string(block, "frame", w),
            method=_string(prov, "method", pw),
            provenance=provenance,
            sensor_terms=terms,
            sigma_given=bool(block.get("sigma_given", False)),
            downweighted=tuple(str(x) for x in downweighted),
            residual_rms=np.full(n, math.nan) if rms is None else rms,
            n_rows=n_rows,
        )
    except ValueError as exc:
        raise CalibrationFileError(f"'{w}': {exc}") from None


__all__ = [
    "EQUATION",
    "FORMAT",
    "TERM_NAMES",
    "UNKNOWN_ORIENTATION_NOTE",
    "VERSION",
    "CalibrationFileError",
    "ImuCalibration",
    "dumps",
    "load_calibration",
    "write_text_atomic",
]
