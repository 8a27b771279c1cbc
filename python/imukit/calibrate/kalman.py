"""Calibration by Kalman filtering (docs/model.md section 3, the Kalman filter).

The filter estimates the same parameters as :func:`imukit.calibrate.least_squares`,
sensor by sensor, ``theta_i = [m_i1, m_i2, m_i3, b_i]``, one sample at a time::

    z_out,k,i = [z_in,k ; 1] . theta_i + v,    v ~ N(0, sigma_i^2)
    theta_k   = theta_{k-1} + w_k,             w ~ N(0, process_std^2) per step

Its by-product is the covariance of theta, the input of :mod:`imukit.budget`.
With ``process_std = 0`` and no prior it is the least-squares solution (it is a
QR update of the same problem: the Rust core keeps the filter in
square-root information form); with process noise it tracks drifting parameters
(a bias random walk, an ageing scale factor). Innovations can be gated by a
chi-square test (``gate_probability``), non-finite rows skipped and counted.

- :func:`kalman`: one call over all the data, returns a :class:`KalmanCalibration`
  (a :class:`Calibration` with the run's figures and, on request, the decimated
  history of the estimate and its std).
- :class:`KalmanCalibrator`: the same filter fed chunk by chunk, with
  :meth:`~KalmanCalibrator.state` / :meth:`~KalmanCalibrator.from_state` to stop
  and resume a long run. Chunked updates give the same answer as one call.

Sensor-level terms (``sensor_terms=("asymmetry", "k2", "k3")``) are regressed on
each sensor's linear response ``u_i = (M0 z_in)_i`` at a nominal ``M0``
(``nominal_M``, or the prior's M): the filter stays linear and exact, and the
terms equal those of least squares' model to first order in ``M - M0``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, Literal

import numpy as np
import numpy.typing as npt

from imukit import _core
from imukit._arrays import FloatArray, as_float_array, as_rows
from imukit._deprecation import renamed
from imukit.calibrate.errors import UnobservableError
from imukit.calibrate.kalman_settings import (
    gate_threshold,
    new_core_filter,
    parameter_names,
    prior_arg,
    process_std_arg,
    sigma_arg,
)
from imukit.calibrate.least_squares import check_input_units, known_input_rows
from imukit.calibrate.observability import SINGULAR_RTOL, count_distinct, unobservable_error
from imukit.calibrate.result import (
    KINDS,
    Calibration,
    Provenance,
    sha256_of_arrays,
)
from imukit.calibrate.sensor_terms import SensorTerms, sensor_terms_arg

NanPolicy = Literal["skip", "raise"]
KALMAN_TERMS = ("asymmetry", "k2", "k3")
"""Sensor-level terms the filter can estimate."""
_OTHER_TERMS = "the Kalman filter estimates these; dead zone and quantization: use least_squares"
STATE_FORMAT = "imukit.kalman_state"
STATE_VERSION = 1
MAX_REPORTED = 10_000
"""At most this many rejected sample indices are kept (all are counted)."""


@dataclass(frozen=True)
class KalmanHistory:
    """Decimated history of the estimate and its standard deviation.

    Parameters
    ----------
    index
        (L,) 0-based sample index after which each record was taken.
    estimate
        (L, P) estimate of theta (``parameter_names`` order); NaN while undetermined.
    std
        (L, P) standard deviation of theta; inf while undetermined.
    parameter_names
        The P names (``m_11, m_12, m_13, b_1, ...`` and the sensor-level terms).
    """

    index: npt.NDArray[np.int64]
    estimate: FloatArray
    std: FloatArray
    parameter_names: tuple[str, ...]


@dataclass(frozen=True, eq=False)
class KalmanCalibration(Calibration):
    """A :class:`Calibration` estimated by the Kalman filter, with its run figures.

    Keyword-only (beyond :class:`Calibration`)
    ------------------------------------------
    history
        :class:`KalmanHistory` when asked (``history=True``), else None.
    rejected
        Indices of the samples the innovation gate rejected (at most 10 000 listed).
    n_rejected
        Number of rejected samples.
    n_nan_skipped
        Number of rows skipped because they held NaN or inf.
    nis_mean
        Mean normalised innovation squared per sensor over the run (about 1 when
        ``sigma`` and ``process_std`` describe the data; NaN if unknown).
    full_covariance
        (P, P) covariance of every estimated parameter, sensor-level terms included.
    """

    _: KW_ONLY
    history: KalmanHistory | None = None
    rejected: tuple[int, ...] = ()
    n_rejected: int = 0
    n_nan_skipped: int = 0
    nis_mean: float = math.nan
    full_covariance: FloatArray | None = None


# The calibrator ------------------------------------------------------------------


class KalmanCalibrator:
    """Streaming Kalman-filter calibration: feed chunks, ask for the result any time.

    Parameters
    ----------
    sigma
        Measurement-noise std: output noise of one sample, one number or (N,) per
        sensor (output units, > 0). ``measurement_std`` is its deprecated name.
    process_std
        Random-walk std per step of the parameters: one number, (p,) for every
        sensor's ``[m_i1, m_i2, m_i3, b_i, terms...]``, (N, p) or (N p,). 0: constant
        parameters (the least-squares solution).
    prior
        None (diffuse: no knowledge), a :class:`Calibration`, or a pair
        ``(mean (N p,), covariance (N p, N p))`` over theta.
    n_sensors
        N; needed only when ``sigma`` is one number and no chunk was
        given yet (otherwise taken from it or from the first chunk).
    history_length
        Keep a decimated history of at most this many records (0: none); the
        spacing doubles when it is full, so memory stays bounded.
    history_stride
        Initial spacing of the history records, in samples.
    gate_probability
        Reject a sample when its normalised innovation squared exceeds this
        quantile of the chi-square distribution with N degrees of freedom
        (e.g. 0.9999); None: no gating. The gate is active once a sample can be
        predicted (the first samples of a diffuse start are always accepted).
    nan_policy
        ``"skip"``: rows with NaN/inf are skipped and counted; ``"raise"``: a
        chunk holding one is refused with a ValueError (the filter is unchanged).
    sensor_terms
        Any of ``"asymmetry"``, ``"k2"``, ``"k3"``, regressed on ``u_i = (M0 z_in)_i``.
    nominal_M
        (N, 3) ``M0`` for the sensor-level regressors (default: the prior's M).
    kind, input_unit, output_unit, frame, source
        Recorded in the result.
    """

    def __init__(
        self,
        *,
        sigma: Any = None,
        process_std: Any = 0.0,
        prior: Any = None,
        n_sensors: int | None = None,
        history_length: int = 0,
        history_stride: int = 1,
        gate_probability: float | None = None,
        nan_policy: NanPolicy = "skip",
        sensor_terms: Sequence[str] | None = None,
        nominal_M: Any = None,
        kind: str = "accelerometer",
        input_unit: str = "",
        output_unit: str = "",
        frame: str = "body",
        source: str = "",
        measurement_std: Any = None,
    ) -> None:
        sigma = renamed(
            "measurement_std",
            measurement_std,
            "sigma",
            sigma,
            default=None,
            where="KalmanCalibrator",
        )
        if sigma is None:
            sigma_arg(None, 1)
        if nan_policy not in ("skip", "raise"):
            raise ValueError(f"nan_policy must be 'skip' or 'raise'; got {nan_policy!r}")
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {KINDS}; got {kind!r}")
        if int(history_length) < 0 or int(history_stride) < 1:
            raise ValueError(
                f"history_length must be >= 0 and history_stride >= 1; got "
                f"{history_length} and {history_stride}"
            )
        self._sigma_arg = sigma
        self._process_std_arg = process_std
        self._prior_arg = prior
        self._prior_kind = "diffuse" if prior is None else "gaussian"
        self._history_length = int(history_length)
        self._history_stride = int(history_stride)
        self._gate_probability = gate_probability
        self._nan_policy: NanPolicy = nan_policy
        self._terms = sensor_terms_arg(sensor_terms, allowed=KALMAN_TERMS, advice=_OTHER_TERMS)
        self._nominal_M_arg = nominal_M
        self._meta: dict[str, str] = {
            "kind": kind,
            "input_unit": input_unit,
            "output_unit": output_unit,
            "frame": frame,
            "source": source,
        }
        self._filter: _core.KalmanFilter | None = None
        self._config: dict[str, Any] = {}
        self._condition_inputs: list[FloatArray] = []
        self._input_max_abs = np.zeros(3)
        std = np.asarray(sigma, dtype=object)
        n = n_sensors if n_sensors is not None else (std.size if std.ndim == 1 else None)
        if n is not None:
            self._build(int(n))

    # Construction -----------------------------------------------------------------

    def _build(self, n: int) -> None:
        if n < 1:
            raise ValueError(f"n_sensors must be >= 1; got {n}")
        p = 4 + len(self._terms)
        sig = sigma_arg(self._sigma_arg, n)
        q = process_std_arg(self._process_std_arg, n, p)
        prior = prior_arg(self._prior_arg, n, p)
        axes = np.zeros((0, 3))
        if self._terms:
            m0 = self._nominal_M_arg
            if m0 is None and isinstance(self._prior_arg, Calibration):
                m0 = self._prior_arg.M
            if m0 is None and prior is not None:
                m0 = prior[0].reshape(n, p)[:, :3]
            if m0 is None:
                raise ValueError(
                    "sensor_terms need the sensors' nominal linear response: pass nominal_M "
                    f"(({n}, 3), output units per input unit) or a prior"
                )
            axes = as_rows("nominal_M", m0, 3)
            if axes.shape[0] != n or not np.all(np.isfinite(axes)):
                raise ValueError(f"nominal_M must be finite ({n}, 3); got {axes.shape}")
        if self._nominal_M_arg is not None and not self._terms:
            m0 = as_float_array("nominal_M", self._nominal_M_arg)
            if m0.shape != (n, 3) or not np.all(np.isfinite(m0)):
                raise ValueError(
                    f"nominal_M must be finite ({n}, 3) (and is used only with sensor_terms); "
                    f"got {m0.shape}"
                )
        gate = gate_threshold(self._gate_probability, n)
        self._config = {
            "n_sensors": n,
            "terms": list(self._terms),
            "sigma": sig.tolist(),
            "process_std": q.tolist(),
            "axes": axes.tolist(),
            "gate_probability": self._gate_probability,
            "gate_threshold": gate,
            "nan_policy": self._nan_policy,
            "history_length": self._history_length,
            "history_stride": self._history_stride,
            **self._meta,
        }
        self._filter = new_core_filter(self._config, prior, max_reported=MAX_REPORTED)

    # Feeding ------------------------------------------------------------------------

    def update(self, z_in_chunk: Any, z_out_chunk: Any) -> None:
        """Fold in a chunk: ``z_in_chunk`` (K, 3) known inputs, ``z_out_chunk`` (K, N) outputs."""
        z = as_rows("z_in_chunk", z_in_chunk, 3)
        y = as_float_array("z_out_chunk", z_out_chunk)
        if y.ndim == 1 and y.shape[0] == z.shape[0]:
            y = y[:, np.newaxis]
        if y.ndim != 2 or y.shape[0] != z.shape[0]:
            raise ValueError(
                f"z_out_chunk must be (K, N) with K = len(z_in_chunk) = {z.shape[0]}; got {y.shape}"
            )
        if self._filter is None or self.n_samples == 0:
            # Unit mistakes (g for m/s^2, deg/s for rad/s) show in the first chunk.
            check_input_units(
                z[np.all(np.isfinite(z), axis=1)], self._meta["kind"], self._meta["input_unit"]
            )
        if self._filter is None:
            self._build(y.shape[1])
        assert self._filter is not None
        n = self._config["n_sensors"]
        if y.shape[1] != n:
            raise ValueError(
                f"z_out_chunk must have {n} columns (one per sensor); got {y.shape[1]}"
            )
        self._filter.update(z, y)
        finite_rows = np.all(np.isfinite(z), axis=1)
        if np.any(finite_rows):
            self._input_max_abs = np.maximum(
                self._input_max_abs, np.max(np.abs(z[finite_rows]), axis=0)
            )
        # A few distinct inputs are kept to word an UnobservableError (bounded).
        if len(self._condition_inputs) < 64:
            finite = z[np.all(np.isfinite(z), axis=1)][:4096]
            self._condition_inputs.append(np.unique(finite, axis=0)[:16])

    # Reading ------------------------------------------------------------------------

    @property
    def n_samples(self) -> int:
        """Rows seen so far (used, rejected and skipped)."""
        return 0 if self._filter is None else int(self._filter.stats().samples)

    def _core_filter(self) -> _core.KalmanFilter:
        if self._filter is None:
            raise ValueError("no data yet: call update() with a first chunk")
        return self._filter

    def result(self) -> KalmanCalibration:
        """The calibration so far, with the run's figures.

        A streaming run keeps no data, so ``residuals`` is empty (K = 0) and
        ``residual_rms`` NaN; :func:`kalman` fills them in.

        Raises
        ------
        UnobservableError
            When the data so far does not determine every parameter.
        """
        return self._result(None, "")

    def _result(self, residuals: FloatArray | None, input_sha256: str) -> KalmanCalibration:
        f = self._core_filter()
        cfg = self._config
        n = int(cfg["n_sensors"])
        terms = tuple(cfg["terms"])
        p = 4 + len(terms)
        weak = f.undetermined()
        if weak:
            raise self._unobservable(f, weak, n, p, terms)
        theta, cov = f.estimate()
        stats = f.stats()
        th = theta.reshape(n, p)
        mb = np.array([i * p + j for i in range(n) for j in range(4)])
        cov4 = cov[np.ix_(mb, mb)]
        cond = self._condition_number(f)
        sensor_terms = None
        if terms:
            std = np.sqrt(np.diag(cov)).reshape(n, p)
            sensor_terms = tuple(
                SensorTerms(
                    **{t: float(th[i, 4 + j]) for j, t in enumerate(terms)},
                    **{t + "_std": float(std[i, 4 + j]) for j, t in enumerate(terms)},
                )
                for i in range(n)
            )
        used = int(stats.used)
        nis_count = int(stats.nis_count)
        nis_mean = float(stats.nis_sum) / (nis_count * n) if nis_count else math.nan
        rejected = tuple(int(k) for k in f.rejected())
        history = None
        if int(cfg["history_length"]) > 0:
            record = f.history()
            history = KalmanHistory(
                index=record.index.astype(np.int64),
                estimate=record.estimate,
                std=record.std,
                parameter_names=parameter_names(n, terms),
            )
        if residuals is None:
            res, rms = np.zeros((0, n)), np.full(n, math.nan)
        else:
            res = residuals
            with np.errstate(invalid="ignore"):
                rms = np.sqrt(np.nanmean(res**2, axis=0))
        method_info: dict[str, Any] = {
            "sigma": list(cfg["sigma"]),
            "process_std": list(cfg["process_std"]),
            "prior": self._prior_kind,
            "gate_probability": cfg["gate_probability"],
            "n_samples": int(stats.samples),
            "n_used": used,
            "n_rejected": int(stats.rejected),
            "n_nan_skipped": int(stats.nan_skipped),
            "nis_mean": nis_mean if math.isfinite(nis_mean) else None,
            "layout": f.mode(),
        }
        if terms:
            method_info["sensor_terms_about_M0"] = [list(r) for r in cfg["axes"]]
        meta = self._meta
        return KalmanCalibration(
            M=th[:, :3],
            b=th[:, 3],
            covariance=cov4,
            residuals=res,
            sigma=np.asarray(cfg["sigma"], dtype=np.float64),
            dof=used - p,
            condition_number=cond,
            kind=meta["kind"],  # type: ignore[arg-type]
            input_unit=meta["input_unit"],
            output_unit=meta["output_unit"],
            frame=meta["frame"],
            method="kalman",
            provenance=Provenance(
                source=meta["source"], input_sha256=input_sha256, method_info=method_info
            ),
            sensor_terms=sensor_terms,
            sigma_given=True,
            residual_rms=rms,
            n_rows=used,
            history=history,
            rejected=rejected,
            n_rejected=int(stats.rejected),
            n_nan_skipped=int(stats.nan_skipped),
            nis_mean=nis_mean,
            full_covariance=cov,
        )

    def _condition_number(self, f: _core.KalmanFilter) -> float:
        """2-norm condition number of the design ``[z_in, 1]``, columns scaled by
        their largest magnitude (the definition :func:`least_squares` reports).
        """
        info = f.information()[:4, :4]
        scale = np.append(self._input_max_abs, 1.0)
        scale[scale == 0] = 1.0
        ev = np.linalg.eigvalsh(info / np.outer(scale, scale))
        return float(math.sqrt(ev[-1] / ev[0])) if ev[0] > 0 else math.inf

    def _unobservable(
        self, f: _core.KalmanFilter, weak: list[int], n: int, p: int, terms: tuple[str, ...]
    ) -> UnobservableError:
        names = parameter_names(n, terms)
        kind = str(self._config.get("kind", "accelerometer"))
        info = f.information()[:4, :4]
        scale = np.sqrt(np.diag(info))
        scale[scale == 0] = 1.0
        w, v = np.linalg.eigh(info / np.outer(scale, scale))
        null = v[:, np.sqrt(np.clip(w, 0.0, None) / max(w[-1], 1e-300)) < 1e3 * SINGULAR_RTOL]
        if null.shape[1] and null.shape[1] < 4:
            seen = np.concatenate([np.zeros((0, 3)), *self._condition_inputs])
            err = unobservable_error(
                null, scale, n, kind=kind, n_distinct=max(count_distinct(seen), 4)
            )
            return UnobservableError(
                f"the Kalman filter: {err}", parameters=err.parameters, advice=err.advice
            )
        listed = ", ".join(names[j] for j in weak)
        advice = "add conditions that excite these parameters (inputs along every axis, both signs)"
        return UnobservableError(
            f"the data so far does not determine {listed}; {advice}",
            parameters=tuple(names[j] for j in weak),
            advice=advice,
        )

    # Stop and resume ----------------------------------------------------------------

    def state(self) -> dict[str, Any]:
        """Everything needed to resume: configuration and filter state.

        The dict holds only JSON-compatible values (finite numbers, strings,
        lists, null), so ``json.dump(cal.state(), f, allow_nan=False)`` saves it;
        :meth:`from_state` resumes.
        """
        f = self._core_filter()
        snap = f.snapshot()
        plain: dict[str, Any] = {
            k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in snap.items()
        }
        # Strict JSON has no NaN/inf: undetermined history entries become null.
        for key in ("history_estimate", "history_std"):
            plain[key] = [x if math.isfinite(x) else None for x in plain[key]]
        return {
            "format": STATE_FORMAT,
            "version": STATE_VERSION,
            "config": dict(self._config),
            "prior": self._prior_kind,
            "input_max_abs": self._input_max_abs.tolist(),
            "snapshot": plain,
        }

    @classmethod
    def from_state(cls, state: Mapping[str, Any]) -> KalmanCalibrator:
        """Resume from :meth:`state`: continuing gives the same result as never stopping."""
        if not isinstance(state, Mapping) or state.get("format") != STATE_FORMAT:
            raise ValueError(
                f"state must be a dict from KalmanCalibrator.state() (format {STATE_FORMAT!r})"
            )
        if state.get("version") != STATE_VERSION:
            raise ValueError(
                f"state version {state.get('version')!r} is not supported (this imukit reads "
                f"version {STATE_VERSION})"
            )
        try:
            config = dict(state["config"])
            snap = dict(state["snapshot"])
            terms = config["terms"]
            out = cls(
                # Saved states before the word sigma was used say measurement_std.
                sigma=config["sigma"] if "sigma" in config else config["measurement_std"],
                process_std=config["process_std"],
                history_length=config["history_length"],
                history_stride=config["history_stride"],
                gate_probability=config["gate_probability"],
                nan_policy=config["nan_policy"],
                sensor_terms=terms,
                nominal_M=config["axes"] if terms else None,
                **{k: config[k] for k in ("kind", "input_unit", "output_unit", "frame", "source")},
            )
            out._prior_kind = str(state.get("prior", "gaussian"))
            out._input_max_abs = np.asarray(state["input_max_abs"], dtype=np.float64).reshape(3)
            arrays = {
                "r": np.float64,
                "y": np.float64,
                "history_estimate": np.float64,
                "history_std": np.float64,
                "history_index": np.uint64,
                "rejected_index": np.uint64,
            }
            fill = {"history_estimate": math.nan, "history_std": math.inf}
            for key, missing in fill.items():
                snap[key] = [missing if x is None else x for x in snap[key]]
            for key, dtype in arrays.items():
                snap[key] = np.asarray(snap[key], dtype=dtype).ravel()
        except (KeyError, TypeError) as exc:
            raise ValueError(f"state is incomplete or malformed: {exc}") from None
        f = out._core_filter()
        f.load_snapshot(snap)
        return out


def kalman(
    z_in: Any,
    z_out: Any,
    *,
    sigma: Any = None,
    process_std: Any = 0.0,
    prior: Any = None,
    history: bool = False,
    history_length: int = 1000,
    gate_probability: float | None = None,
    nan_policy: NanPolicy = "skip",
    sensor_terms: Sequence[str] | None = None,
    nominal_M: Any = None,
    kind: str = "accelerometer",
    input_unit: str = "",
    output_unit: str = "",
    frame: str = "body",
    source: str = "",
    measurement_std: Any = None,
) -> KalmanCalibration:
    """Estimate ``z_out = M z_in + b`` by Kalman filtering, with the parameter covariance.

    Parameters
    ----------
    z_in
        (K, 3) known inputs (m/s^2 or rad/s, or ``input_unit``), in time order.
    z_out
        (K, N) measured outputs (output units).
    sigma
        Measurement-noise std: output noise of one sample, one number or (N,)
        (output units, > 0). Required. ``measurement_std`` is its deprecated name.
    process_std
        Random-walk std per step of the parameters (one number, (p,), (N, p) or
        (N p,), p = 4 + number of sensor terms); 0 (default): constant
        parameters, and the result equals :func:`least_squares` with the same ``sigma``.
    prior
        None (diffuse), a :class:`Calibration`, or ``(mean, covariance)`` over theta.
    history
        True: record the estimate and its std along the run, decimated to at
        most ``history_length`` records (``KalmanCalibration.history``).
    history_length
        Maximum number of history records.
    gate_probability
        Chi-square gate on the innovation (e.g. 0.9999), None: no gating. The
        rejected samples are listed in ``rejected`` and counted in ``n_rejected``.
    nan_policy
        ``"skip"`` rows holding NaN/inf (counted in ``n_nan_skipped``) or ``"raise"``.
    sensor_terms, nominal_M
        Sensor-level terms (``"asymmetry"``, ``"k2"``, ``"k3"``) and the nominal
        M they are regressed about (see :class:`KalmanCalibrator`). Without
        ``nominal_M`` (and without a prior) M0 is estimated from the data: a
        pass without the terms, refined by one with them (three filter passes).
    kind, input_unit, output_unit, frame, source
        Recorded in the result.

    Returns
    -------
    KalmanCalibration
        A :class:`Calibration` (``M``, ``b``, ``covariance`` (4N, 4N), ``residuals``
        (K, N) of the final estimate, ``sigma``, ``dof``,
        ``condition_number``, ``method = "kalman"``) with the run's figures.

    Raises
    ------
    UnobservableError
        When the data does not determine every parameter.
    ValueError
        Mismatched lengths, non-positive noise std, a prior covariance that is
        not positive definite, NaN rows with ``nan_policy="raise"``, or a filter
        that lost positive definiteness.
    """
    sigma = renamed(
        "measurement_std", measurement_std, "sigma", sigma, default=None, where="kalman"
    )
    z, y = known_input_rows(z_in, z_out)
    k_rows = z.shape[0]
    length = int(history_length) if history else 0
    if history and length < 1:
        raise ValueError(f"history_length must be >= 1; got {history_length}")
    common: dict[str, Any] = {
        "sigma": sigma,
        "n_sensors": y.shape[1],
        "gate_probability": gate_probability,
        "nan_policy": nan_policy,
        "kind": kind,
    }
    m0 = nominal_M
    terms = sensor_terms_arg(sensor_terms, allowed=KALMAN_TERMS, advice=_OTHER_TERMS)
    if terms and m0 is None and prior is None:
        # No nominal response given: take it from a pass without the terms,
        # refined by one pass with them, so that the regressors sit on the
        # estimated linear response (least squares' model, to first order).
        first = KalmanCalibrator(**common)
        first.update(z, y)
        m0 = first.result().M
        second = KalmanCalibrator(
            **common, process_std=process_std, sensor_terms=terms, nominal_M=m0
        )
        second.update(z, y)
        m0 = second.result().M
    cal = KalmanCalibrator(
        **common,
        process_std=process_std,
        prior=prior,
        history_length=length,
        history_stride=max(1, math.ceil(k_rows / length)) if length else 1,
        sensor_terms=terms,
        nominal_M=m0,
        input_unit=input_unit,
        output_unit=output_unit,
        frame=frame,
        source=source,
    )
    cal.update(z, y)
    f = cal._core_filter()
    if f.undetermined():
        finite = z[np.all(np.isfinite(z), axis=1)]
        cal._condition_inputs = [finite]
    try:
        theta, _ = f.estimate()
    except ValueError:
        return cal.result()  # raises the UnobservableError
    n = y.shape[1]
    terms = tuple(cal._config["terms"])
    th = theta.reshape(n, 4 + len(terms))
    pred = z @ th[:, :3].T + th[:, 3]
    if terms:
        u = z @ np.asarray(cal._config["axes"], dtype=np.float64).T
        regress = {"asymmetry": 0.5 * np.abs(u), "k2": u**2, "k3": u**3}
        for j, t in enumerate(terms):
            pred = pred + regress[t] * th[:, 4 + j]
    return cal._result(y - pred, sha256_of_arrays(z, y))


__all__ = [
    "KALMAN_TERMS",
    "KalmanCalibration",
    "KalmanCalibrator",
    "KalmanHistory",
    "kalman",
]
