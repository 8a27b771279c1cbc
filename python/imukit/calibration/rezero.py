"""Re-zeroing a calibration's bias from a new rest, keeping everything else.

A bias moves after a calibration (power cycles, ageing, mounting stress) while
the scale factor, the misalignment and the temperature shape hold. A short rest
recording then gives a new bias at T_0, ``b_0``; ``M``, ``M(T)`` and the
temperature terms ``b(T) - b(T_0)`` are kept. The dynamic terms of a temperature
model (gradient, rate, branch: ``c_g (D - S) + c_r r + c_h h``, docs/model.md
section 10) are added to the polynomial's bias and do not involve ``b_0``: they
are kept too, and their part of the bias at the rest is taken off with the states
the rest's own recording gives them (as compensating that recording computes them),
their coefficients' uncertainty propagated like that of ``b_1..b_p``.

What one rest can and cannot tell (the pose of the rest is unknown):

- **gyroscope**: at rest the true input is the earth's rate, 7.29e-5 rad/s, in
  a direction unknown in the sensor frame. The bias is re-estimated on every
  axis: ``b_0' = mean(raw - S_g a - sum_k b_k (T - T_0)^k)``. The earth's rate
  is absorbed into it; its covariance carries it as a systematic term of
  variance ``|M_0 w_E|^2 / 3`` per axis (``earth_rate=0`` to leave it out, e.g.
  for a consumer gyro whose noise hides it, or a rest on a de-rotated table).
- **accelerometer**: at rest the true input is gravity, of known magnitude g in
  an unknown direction. The compensated rest ``a = M(T)^+ (raw - b(T))`` must
  have ``|a| = g``: one equation per pose. So one rest re-estimates the bias only
  along its gravity direction (``M a``, the direction the sensor felt gravity in):
  the two components across it look exactly like a tilt of the unknown pose and
  are kept from the old calibration. Rests in two poses determine two
  directions, in three or more non-coplanar poses all three (the recording's
  static intervals are found and each taken as a pose). The undetermined
  directions are reported (``determined``), their bias and uncertainty are the
  old ones.

The new covariance is the linear propagation of everything the estimate uses:
the rests' noise (the sample covariance of each rest's mean, or, when the rest
drifts more than white noise explains, of the means of 20 blocks), the old
covariance of the temperature terms (through the rest's mean powers of
``T - T_0``; zero at T_0), of ``M`` (for the accelerometer: a scale-factor
error along gravity is a bias error there) and of the old bias (kept in the
undetermined directions). ``M`` within one rest is taken at its mean temperature
(exact for the default linear ``M(T)``). The provenance of every kind records
the rezero (``method_info["rezero"]``, one entry per rezero, with the previous
provenance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.earth import EARTH_RATE, STANDARD_GRAVITY
from imukit.errors import BadInputError, DataError
from imukit.io.recording import KIND_FIELD

if TYPE_CHECKING:
    from imukit.calibration.result import Calibration, ImuCalibration
    from imukit.io.recording import Recording

BLOCKS = 20
"""Blocks of a rest whose means check its noise for drift (correlated noise)."""
RANK_TOLERANCE = 0.1
"""A direction counts as determined when its singular value of the rests' gravity
directions is above this fraction of the largest (poses at least ~6 deg apart)."""


@dataclass(frozen=True)
class KindRezero:
    """What a rezero did to one sensor kind.

    Attributes
    ----------
    kind
        ``"accelerometer"`` or ``"gyroscope"``.
    old_bias, new_bias
        (N,) ``b_0`` before and after, the calibration's output unit.
    shift
        (N,) ``new_bias - old_bias``.
    covariance
        (N, N) covariance of ``new_bias``.
    std
        (N,) standard deviation of ``new_bias``.
    determined
        (r, N) orthonormal directions (output frame) along which the bias was
        re-estimated: r = N for the gyroscope, one per independent pose for the
        accelerometer. Across them the old bias is kept.
    n_rests, n_samples
        Rests used and their samples.
    temperature
        Mean temperature of the rest in the model's unit, or None without a
        temperature model.
    noise
        ``"white"`` or ``"block means"``: how the rests' noise was measured.
    notes
        What the user should know, in words.
    """

    kind: str
    old_bias: FloatArray
    new_bias: FloatArray
    shift: FloatArray
    covariance: FloatArray
    std: FloatArray
    determined: FloatArray
    n_rests: int
    n_samples: int
    temperature: float | None
    noise: str
    notes: tuple[str, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary (the provenance entry)."""
        return {
            "kind": self.kind,
            "old_bias": self.old_bias.tolist(),
            "new_bias": self.new_bias.tolist(),
            "shift": self.shift.tolist(),
            "std": [x if math.isfinite(x) else None for x in self.std.tolist()],
            "determined_directions": self.determined.tolist(),
            "rests": self.n_rests,
            "samples": self.n_samples,
            "temperature_mean": self.temperature,
            "noise": self.noise,
            "notes": list(self.notes),
        }


@dataclass(frozen=True)
class RezeroResult:
    """The re-zeroed calibration and what was done per kind."""

    calibration: ImuCalibration
    kinds: dict[str, KindRezero]


@dataclass(frozen=True)
class _View:
    """One kind's parameters as polynomials: bias (p + 1, N), matrix (q + 1, N, 3),
    the dynamic terms' coefficients (J, N) (J = 0 without them), and the covariance
    (P, P) over [bias.ravel(), matrix.ravel(), dynamics.ravel()] (the model's layout).
    """

    bias: FloatArray
    matrix: FloatArray
    dynamics: FloatArray
    covariance: FloatArray
    uncertainty_known: bool


def _calibration_index(n: int, p1: int) -> tuple[np.ndarray, np.ndarray]:
    """Positions in the thermal layout of the Calibration's theta
    ``[m_11, m_12, m_13, b_1, ...]``: (b_0 positions, M_0 positions) per theta entry.
    """
    nb = n * p1
    theta_pos = np.array(
        [nb + 3 * i + j if j < 3 else i for i in range(n) for j in range(4)], dtype=np.intp
    )
    return theta_pos, np.arange(4 * n)


def _view(cal: ImuCalibration, kind: str) -> _View:
    c = cal[kind]
    rec = cal.temperature.get(kind) if cal.temperature else None
    n = c.n_sensors
    dynamics = np.zeros((0, n))
    if rec is None:
        bias = c.b[np.newaxis].copy()
        matrix = c.M[np.newaxis].copy()
    else:
        bias = np.array(rec.model.bias)
        matrix = np.array(rec.model.matrix)
        if rec.model.dynamics is not None:
            dynamics = np.array(rec.model.dynamics.coefficients)
    p1 = bias.shape[0]
    size = bias.size + matrix.size + dynamics.size
    cov = np.zeros((size, size))
    known = True
    model_cov = None if rec is None else rec.model.covariance
    if model_cov is not None and np.all(np.isfinite(model_cov)):
        cov[:] = model_cov
    elif rec is not None:
        known = False
    base = rec is None or model_cov is None or any("from base" in f for f in rec.model.fixed)
    if base:
        # b_0 and M_0 come from the constant calibration (its own covariance)
        theta_pos, theta_idx = _calibration_index(n, p1)
        cc = np.asarray(c.covariance)
        if np.all(np.isfinite(cc)):
            cov[np.ix_(theta_pos, theta_pos)] = cc[np.ix_(theta_idx, theta_idx)]
        else:
            known = False
    return _View(bias, matrix, dynamics, cov, known)


def _rest_noise(e: FloatArray) -> tuple[FloatArray, bool]:
    """Covariance (N, N) of the mean of one rest's residuals ``e`` (n, N), and
    whether it came from block means (the rest drifts beyond white noise).
    """
    n = e.shape[0]
    white = np.atleast_2d(np.cov(e, rowvar=False)) / n if n > 1 else np.zeros((e.shape[1],) * 2)
    if n < 10 * BLOCKS:
        return white, False
    from scipy.stats import chi2

    m = n // BLOCKS
    means = e[: m * BLOCKS].reshape(BLOCKS, m, -1).mean(axis=1)
    blocks = np.atleast_2d(np.cov(means, rowvar=False)) / BLOCKS
    limit = chi2.ppf(0.99, BLOCKS - 1) / (BLOCKS - 1)
    if np.trace(blocks) > limit * np.trace(white):
        return blocks, True
    return white, False


def _input_scale(c: Calibration, si_value: float) -> float:
    """``si_value`` (m/s^2 or rad/s) in the calibration's input unit."""
    from imukit.units import parse_unit

    q = KIND_FIELD[c.kind]
    u = parse_unit(c.input_unit, q)
    if u is None or u.scale is None:
        raise BadInputError(
            f"the {c.kind} calibration's input_unit {c.input_unit!r} is not a physical unit: "
            "a rest's gravity or earth rate cannot be expressed in it"
        )
    return float((si_value - u.offset) / u.scale)


def _rezero_kind(
    cal: ImuCalibration,
    kind: str,
    raw: FloatArray,
    temperature: FloatArray | None,
    t: FloatArray | None,
    rests: np.ndarray,
    *,
    gravity: float,
    earth_rate: float,
) -> tuple[KindRezero, FloatArray, FloatArray]:
    """(summary, new thermal covariance (P, P), new Calibration covariance (4N, 4N))."""
    c = cal[kind]
    rec = cal.temperature.get(kind) if cal.temperature else None
    v = _view(cal, kind)
    n = c.n_sensors
    p1, q1 = v.bias.shape[0], v.matrix.shape[0]
    nb = v.bias.size
    notes: list[str] = []
    if raw.ndim != 2 or raw.shape[1] != n:
        raise BadInputError(f"the {kind} rest must be (K, {n}); got shape {raw.shape}")
    if not np.all(np.isfinite(raw)):
        raise BadInputError(f"the {kind} rest holds NaN or infinite samples")
    dt = np.zeros(raw.shape[0])
    t_mean = None
    reg = np.zeros((raw.shape[0], 0))  # (K, J) the dynamic terms' states
    if rec is not None:
        m = rec.model
        if temperature is None:
            from imukit.thermal.apply import TemperatureRequiredError

            raise TemperatureRequiredError(
                f"the {kind} calibration depends on temperature but the rest has no "
                "temperature: give temperature=, the rest's temperature"
            )
        seen = m.temperature_seen(temperature, t)
        clamped = int(np.count_nonzero((seen < m.low) | (seen > m.high)))
        if clamped:
            notes.append(
                f"{clamped} rest samples outside the fitted temperature range [{m.low:.4g}, "
                f"{m.high:.4g}] {m.temperature_unit}: the model is taken at the range end there"
            )
        dt = np.clip(seen, m.low, m.high) - m.reference
        t_mean = float(np.mean(seen))
        if m.dynamics is not None:
            # the gradient, rate and branch states of the rest, as compensating this
            # recording computes them: their bias is taken off like the polynomial shape
            reg = m.dynamics.regressors(m.states(temperature, t))
    r = len(rests)
    coef = v.dynamics  # (J, N)
    nd = nb + v.matrix.size  # where the dynamic coefficients start in the parameters
    jd = coef.shape[0]
    wd = np.empty((r, jd))  # mean states of the dynamic terms per rest
    w = np.empty((r, p1))  # mean powers (T - T_0)^l per rest
    vq = np.empty((r, q1))
    means = np.empty((r, n))
    noise = []
    counts = np.empty(r)
    blocked = False
    for j, (s, e) in enumerate(rests):
        d = dt[s:e]
        w[j] = [np.mean(d**k) for k in range(p1)]
        vq[j] = [np.mean(d**k) for k in range(q1)]
        wd[j] = reg[s:e].mean(axis=0)
        # b(T_k) (n_j, N), the dynamic terms included
        shape = (d[:, None] ** np.arange(p1)) @ v.bias + reg[s:e] @ coef
        resid = raw[s:e] - shape
        means[j] = raw[s:e].mean(axis=0)
        cov_j, blk = _rest_noise(resid)
        blocked |= blk
        noise.append(cov_j)
        counts[j] = e - s
    if blocked:
        notes.append(
            "the rest drifts more than white noise explains: the new bias's noise part is "
            f"from the spread of {BLOCKS} block means (larger than the white-noise figure)"
        )
    size = nd + coef.size
    a = np.zeros((n, size))  # d b_0' / d theta_old
    dyn_rest = wd @ coef  # (R, N) the dynamic terms' mean bias at each rest
    if kind == "gyroscope":
        frac = counts / counts.sum()
        new_b0 = frac @ (means - w[:, 1:] @ v.bias[1:] - dyn_rest)
        for k in range(1, p1):
            a[:, k * n : (k + 1) * n] = -float(frac @ w[:, k]) * np.eye(n)
        for k in range(jd):
            a[:, nd + k * n : nd + (k + 1) * n] = -float(frac @ wd[:, k]) * np.eye(n)
        extra = sum(f * f * cj for f, cj in zip(frac, noise, strict=True))
        if earth_rate > 0:
            om = _input_scale(c, earth_rate)
            m0 = v.matrix[0]
            extra = extra + (om * om / 3.0) * (m0 @ m0.T)
            notes.append(
                "the earth's rate (direction unknown in the sensor frame) is absorbed into "
                "the new gyroscope bias; its covariance includes it (variance |w_E|^2 / 3 per axis)"
            )
        determined = np.eye(n)
    else:
        g_in = _input_scale(c, gravity)
        mats = np.einsum("jk,kab->jab", vq, v.matrix)  # M at each rest's mean powers
        pinvs = [np.linalg.pinv(mj) for mj in mats]
        delta = np.zeros(n)
        # (R, N) the temperature shape at each rest, the dynamic terms included
        shape_rest = w[:, 1:] @ v.bias[1:] + dyn_rest
        for _ in range(8):  # Gauss-Newton; |a| is nearly linear in the bias
            y = means - v.bias[0] - delta - shape_rest
            acc = np.stack([pj @ yj for pj, yj in zip(pinvs, y, strict=True)])
            norms = np.linalg.norm(acc, axis=1)
            u_rows = np.stack(
                [(aj / nj) @ pj for aj, nj, pj in zip(acc, norms, pinvs, strict=True)]
            )
            f = norms - g_in
            uu, sv, vt = np.linalg.svd(u_rows, full_matrices=False)
            keep = sv > RANK_TOLERANCE * sv[0]
            upinv = (vt[keep].T / sv[keep]) @ uu[:, keep].T  # (N, R)
            # the minimum-norm total change solving the linearised constraints: it
            # stays in the determined directions (none across the poses' gravity)
            step = upinv @ (f + u_rows @ delta) - delta
            delta = delta + step
            if np.max(np.abs(step)) <= 1e-14 * max(1.0, float(np.max(np.abs(means)))):
                break
        new_b0 = v.bias[0] + delta
        determined = vt[keep]
        proj = upinv @ u_rows  # projector onto the determined directions
        a[:, :n] = np.eye(n) - proj
        for k in range(1, p1):
            a[:, k * n : (k + 1) * n] = -upinv @ (w[:, k, None] * u_rows)
        for k in range(jd):
            a[:, nd + k * n : nd + (k + 1) * n] = -upinv @ (wd[:, k, None] * u_rows)
        # M: with a = M^+ y, r = y - M a and u = a / |a|, for M of full column rank
        # d(M^+) = -M^+ dM M^+ + (M^T M)^-1 dM^T (I - M M^+), so
        # d|a| / dM = -(u^T M^+)^T a^T + r ((M^T M)^-1 u)^T; the second term is zero
        # for a square M (r = 0) and of the size |r| / |a| of the first for N > 3
        # (the part of the rest off the range of M: noise and parity-space bias);
        # each times the rest's power of T - T_0. Left out for N > 3: the directions
        # across which the old bias is kept turn with M, a covariance term of relative
        # size ~(|shift| / |g|)^2 (2e-6 for a 0.01 m/s^2 shift, by central differences)
        resid = y - np.einsum("jab,jb->ja", mats, acc)
        gram_u = np.stack(
            [
                np.linalg.solve(mj.T @ mj, aj / nj)
                for mj, aj, nj in zip(mats, acc, norms, strict=True)
            ]
        )
        for k in range(q1):
            g = np.zeros((r, n, 3))
            for j in range(r):
                g[j] = vq[j, k] * (np.outer(resid[j], gram_u[j]) - np.outer(u_rows[j], acc[j]))
            a[:, nb + k * 3 * n : nb + (k + 1) * 3 * n] = upinv @ g.reshape(r, -1)
        sig_f = np.diag([u_rows[j] @ noise[j] @ u_rows[j] for j in range(r)])
        extra = upinv @ sig_f @ upinv.T
        if determined.shape[0] < n:
            notes.append(
                f"{r} rest{'s' if r != 1 else ''} in {determined.shape[0]} "
                f"independent pose{'s' if determined.shape[0] != 1 else ''}: the bias is "
                f"re-estimated along {determined.shape[0]} of {n} directions (the gravity "
                "direction of each pose); across them it is kept from the old calibration (a "
                "bias there looks like a tilt of the unknown pose: rest in 3 non-coplanar "
                "poses to re-estimate it fully)"
            )
    transform = np.eye(size)
    transform[:n] = a
    new_cov = transform @ v.covariance @ transform.T
    new_cov[:n, :n] += extra
    new_cov = 0.5 * (new_cov + new_cov.T)
    cov_b = new_cov[:n, :n]
    if rec is not None and "b_0" in rec.model.fixed and kind == "accelerometer":
        notes.append(
            "the old b_0 was not estimated (a model of the change from T_0 alone): across "
            "the determined directions the bias stays what the file held, not a bias estimate"
        )
    if not v.uncertainty_known:
        notes.append(
            f"the old {kind} calibration's uncertainty is unknown: the new bias's std counts "
            "the rest's noise only"
        )
    theta_pos, theta_idx = _calibration_index(n, p1)
    old_cc = np.asarray(c.covariance)
    if np.all(np.isfinite(old_cc)):
        cal_cov = old_cc.copy()
        cal_cov[np.ix_(theta_idx, theta_idx)] = new_cov[np.ix_(theta_pos, theta_pos)]
    else:
        cal_cov = old_cc
    summary = KindRezero(
        kind=kind,
        old_bias=np.array(c.b),
        new_bias=new_b0,
        shift=new_b0 - c.b,
        covariance=cov_b,
        std=np.sqrt(np.clip(np.diag(cov_b), 0.0, None)),
        determined=determined,
        n_rests=r,
        n_samples=int(counts.sum()),
        temperature=t_mean,
        noise="block means" if blocked else "white",
        notes=tuple(notes),
    )
    return summary, new_cov, cal_cov


def _rests(
    n: int, t: FloatArray | None, accel: FloatArray | None, gyro: FloatArray | None, given: Any
) -> np.ndarray:
    if given is not None:
        rests = np.asarray(given, dtype=np.int64).reshape(-1, 2)
        if rests.size == 0 or np.any(rests[:, 0] < 0) or np.any(rests[:, 1] > n):
            raise BadInputError(f"intervals must be [start, end) sample ranges within 0..{n}")
        if np.any(rests[:, 1] - rests[:, 0] < 2):
            raise BadInputError("every rest interval needs at least 2 samples")
        return rests
    if accel is None or t is None:
        return np.array([[0, n]], dtype=np.int64)  # a gyroscope rest: the whole recording
    from imukit.statics import static_intervals

    found = static_intervals(t, accel[:, :3], None if gyro is None else gyro[:, :3])
    if len(found.intervals) == 0:
        raise DataError(
            "no rest found in the recording (the sensor moved throughout, or too short: "
            "record at least a few seconds at rest)"
        )
    return np.asarray(found.intervals, dtype=np.int64)


def rezero(
    cal: ImuCalibration,
    accel: Any = None,
    gyro: Any = None,
    *,
    t: Any = None,
    temperature: Any = None,
    intervals: Any = None,
    kinds: Any = None,
    gravity: float = STANDARD_GRAVITY,
    earth_rate: float = EARTH_RATE,
    source: str = "",
    input_sha256: str = "",
) -> RezeroResult:
    """Re-zero the bias ``b_0`` of a calibration from a new rest (module docstring).

    Parameters
    ----------
    cal
        The calibration (its ``M``, ``M(T)`` and temperature terms are kept).
    accel, gyro
        (K, N) raw rest samples in each calibration's ``output_unit`` (as for
        :func:`imukit.calibration.apply.compensate`), or None to leave that kind as it is.
    t
        (K,) time stamps, s: to find the rests (static intervals) and for a
        temperature model with a thermal lag.
    temperature
        (K,) sensor temperature in the unit of the file's temperature models (deg C
        or counts); required when a kind given has a temperature model.
    intervals
        (R, 2) half-open sample ranges of the rests; default: the static intervals
        found in the accelerometer (each a pose), or the whole recording when only
        gyroscope samples (or no time) are given.
    kinds
        The kinds to re-zero (default: every kind given samples); e.g.
        ``["gyroscope"]`` with ``accel`` given for the g-sensitivity and the rests.
    gravity
        Local gravity magnitude, m/s^2 (the accelerometer's rest norm).
    earth_rate
        Earth's rotation rate, rad/s, counted in the gyroscope bias's covariance
        (0: left out).
    source, input_sha256
        The rest's name and digest for the provenance.

    Returns
    -------
    RezeroResult
        The new :class:`ImuCalibration` and a :class:`KindRezero` per kind.

    Raises
    ------
    ValueError
        Samples of the wrong shape, no rest found, a temperature-dependent
        calibration without ``temperature`` (TemperatureRequiredError), a unit
        that has no physical value.
    """
    from imukit.calibration.result import Provenance

    if not (math.isfinite(gravity) and gravity > 0):
        raise BadInputError(f"gravity must be a positive number of m/s^2; got {gravity}")
    if not (math.isfinite(earth_rate) and earth_rate >= 0):
        raise BadInputError(f"earth_rate must be >= 0 rad/s; got {earth_rate}")
    given = {
        k: (None if x is None else np.asarray(x, dtype=np.float64))
        for k, x in (("accelerometer", accel), ("gyroscope", gyro))
    }
    present = [k for k, x in given.items() if x is not None]
    if not present:
        raise BadInputError("rezero needs the rest's accel or gyro samples")
    wanted = present if kinds is None else [str(k) for k in kinds]
    for k in wanted:
        if k not in present:
            raise BadInputError(f"no {k} samples given to re-zero its bias")
    from imukit.calibration.match import require_kinds

    require_kinds(cal, wanted)
    size = {given[k].shape[0] for k in present}  # type: ignore[union-attr]
    if len(size) != 1:
        raise BadInputError(f"accel and gyro must have the same number of samples; got {size}")
    n = size.pop()
    tt = None if t is None else np.asarray(t, dtype=np.float64)
    temp = None if temperature is None else np.asarray(temperature, dtype=np.float64)
    for name, arr in (("t", tt), ("temperature", temp)):
        if arr is not None and arr.shape != (n,):
            raise BadInputError(f"{name} must be ({n},) to match the samples; got {arr.shape}")
    rests = _rests(n, tt, given["accelerometer"], given["gyroscope"], intervals)
    new = cal
    out: dict[str, KindRezero] = {}
    from imukit.models.cluster import ClusterModel

    for k in (x for x in ("accelerometer", "gyroscope") if x in wanted):
        ClusterModel(cal[k].M, cal[k].b)  # a rank-deficient M: NotDeterminedError, its null space
    for k in (x for x in ("accelerometer", "gyroscope") if x in wanted):
        raw = given[k]
        assert raw is not None
        if k == "gyroscope" and new.g_sensitivity is not None:
            if given["accelerometer"] is None:
                raise BadInputError(
                    "the calibration has a gyro g-sensitivity S_g: give the rest's accel too"
                )
            from imukit.calibration.apply import compensate

            force = compensate(new, accel=given["accelerometer"], temperature=temp, t=tt)
            assert force.accelerometer is not None
            s = new.g_sensitivity
            from imukit.units import parse_unit

            u = parse_unit(s.input_unit, "accel")
            if u is None or u.scale is None:
                raise BadInputError("the g-sensitivity input_unit must be physical")
            raw = raw - ((force.accelerometer - u.offset) / u.scale) @ s.S.T
        summary, model_cov, cal_cov = _rezero_kind(
            new, k, raw, temp, tt, rests, gravity=gravity, earth_rate=earth_rate
        )
        out[k] = summary
        new = _with_bias(new, k, summary, model_cov, cal_cov, Provenance, source, input_sha256)
    return RezeroResult(new, out)


def _with_bias(
    cal: ImuCalibration,
    kind: str,
    summary: KindRezero,
    model_cov: FloatArray,
    cal_cov: FloatArray,
    provenance: Any,
    source: str,
    input_sha256: str,
) -> ImuCalibration:
    from imukit.calibration.result import ImuCalibration, now_utc

    c = cal[kind]
    old = c.provenance
    info = dict(old.method_info)
    entry = {
        "time": now_utc(),
        "source": source,
        "input_sha256": input_sha256,
        **summary.to_dict(),
        "previous": {"time": old.time, "source": old.source, "input_sha256": old.input_sha256},
    }
    history = info.get("rezero")
    info["rezero"] = [*(history if isinstance(history, list) else []), entry]
    prov = provenance(
        imukit_version="", input_sha256=old.input_sha256, source=old.source, method_info=info
    )
    new_c = replace(c, b=summary.new_bias, covariance=cal_cov, provenance=prov)
    temperature = dict(cal.temperature) if cal.temperature else None
    if temperature is not None and kind in temperature:
        rec = temperature[kind]
        m = rec.model
        cov = None
        if m.covariance is not None:
            cov = np.array(model_cov)
            if any("from base" in f for f in m.fixed):
                # b_0 and M_0 live in the constant calibration (as on_base keeps them)
                zero = np.r_[np.arange(m.n_sensors), m.bias.size + np.arange(3 * m.n_sensors)]
                cov[zero, :] = 0.0
                cov[:, zero] = 0.0
        model = replace(m.rezeroed(summary.new_bias), covariance=cov)
        note = f"b_0 re-zeroed from a rest ({source or 'arrays'}) on {entry['time']}"
        temperature[kind] = replace(rec, model=model, notes=(*rec.notes, note))
    fields = {k: cal[k] for k in cal.kinds}
    fields[kind] = new_c
    return ImuCalibration(
        accelerometer=fields.get("accelerometer"),
        gyroscope=fields.get("gyroscope"),
        g_sensitivity=cal.g_sensitivity,
        noise=cal.noise,
        body_frame=cal.body_frame,
        extra=cal.extra,
        created=cal.created,
        temperature=temperature,
    )


def rezero_recording(
    cal: ImuCalibration,
    rest: Recording,
    kinds: Any = None,
    **options: Any,
) -> RezeroResult:
    """:func:`rezero` from a recording as :func:`imukit.io.read` gives it: each
    kind's samples converted to its calibration's output unit, the temperature
    (K) to the models' unit. ``kinds``: the kinds to re-zero (default: every
    kind both the calibration and the recording have).
    """
    from imukit.calibration.match import (
        CalibrationMismatchError,
        outputs_in_calibration_unit,
        require_kinds,
        require_sensor_count,
    )
    from imukit.thermal.apply import model_temperature

    wanted = (
        list(kinds) if kinds else [k for k in cal.kinds if getattr(rest, KIND_FIELD[k]) is not None]
    )
    if not wanted:
        raise BadInputError(
            f"the rest has none of the calibration's kinds ({', '.join(cal.kinds)})"
        )
    raw: dict[str, FloatArray] = {}
    require_kinds(cal, wanted)
    for k in wanted:
        try:
            data = rest.kind(k)
        except ValueError as exc:
            raise CalibrationMismatchError(str(exc)) from None
        require_sensor_count(cal[k], data, what="rest")
        raw[k] = outputs_in_calibration_unit(cal[k], data, rest.units.get(KIND_FIELD[k], "?"))
    if "gyroscope" in raw and cal.g_sensitivity is not None and rest.accel is not None:
        if "accelerometer" not in raw and "accelerometer" in cal.kinds:
            raw["accelerometer"] = outputs_in_calibration_unit(
                cal["accelerometer"], rest.accel, rest.units.get("accel", "?")
            )
    temperature = None
    if rest.temperature is not None and cal.temperature:
        units = {cal.temperature[k].model.temperature_unit for k in raw if k in cal.temperature}
        if len(units) > 1:
            raise BadInputError(
                "the temperature models of the kinds use different units (deg C and counts): "
                "re-zero one kind at a time"
            )
        model = next((cal.temperature[k].model for k in raw if k in cal.temperature), None)
        if model is not None:
            temperature = model_temperature(model, rest.temperature)
    return rezero(
        cal,
        raw.get("accelerometer"),
        raw.get("gyroscope"),
        t=rest.t,
        temperature=temperature,
        kinds=wanted,
        **options,
    )


__all__ = ["KindRezero", "RezeroResult", "rezero", "rezero_recording"]
