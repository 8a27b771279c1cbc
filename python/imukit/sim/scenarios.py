"""Simulated calibration sessions: tumble tests, rate-table runs, hand-held sessions.

Frames and conventions: body axes are the IMU's; the navigation frame is local
level East-North-Up (ENU). An orientation ``R`` (a scipy ``Rotation``) takes
body to ENU. The IMU rotates about its own origin (no lever arm), so the
accelerometer senses the specific force ``R^T [0, 0, g]`` with ``g`` the WGS-84
normal gravity at the site (:func:`imukit.earth.local_gravity`), and the
gyroscope senses ``omega_body + R^T omega_ie`` with ``omega_ie`` the Earth rate in
ENU (:func:`imukit.earth.earth_rate_enu`; the transport rate is zero at rest on
the Earth).

Every scenario samples at ``rate_hz`` from ``t = 0`` (``t_k = k / rate_hz``, float64 s;
durations are rounded to whole samples, the returned index ranges are exact),
knows its true inputs at every sample (``true_accel``, ``true_gyro``, SI, body
axes), and passes them through the truth (:meth:`ImuTruth` sensors, noise from
``seed``). One ``seed`` makes a run reproducible: a :class:`numpy.random.SeedSequence`
gives one stream for the scenario's random geometry and one for the noise.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from imukit._arrays import FloatArray, as_float_array, finite_scalar
from imukit.earth import DEFAULT_LATITUDE
from imukit.errors import BadInputError
from imukit.sim import orientations as _orient
from imukit.sim.environment import Environment
from imukit.sim.motion import DEFAULT_TREMOR_BAND_HZ, check_tremor, minimum_jerk, trembling_rest
from imukit.sim.truth import TRUTH_FORMAT, TRUTH_VERSION, ImuTruth
from imukit.units import likely_gyro_unit

IntArray = np.ndarray[Any, np.dtype[np.int64]]

DEFAULT_RATE_HZ = 100.0
"""Default sample rate, Hz."""


@dataclass(frozen=True, eq=False)
class Simulation:
    """What every scenario returns.

    Attributes
    ----------
    scenario
        ``"tumble"``, ``"rate-table"`` or ``"handheld"``.
    truth
        The IMU truth the outputs come from.
    environment
        Site gravity and Earth rate.
    rate_hz
        Sample rate, Hz.
    seed
        Seed of the run.
    t
        (K,) sample times, s, from 0.
    accel, gyro
        (K, N) simulated outputs, in the truth's output units (m/s^2 and rad/s,
        or counts).
    true_accel, true_gyro
        (K, 3) the known inputs: specific force (m/s^2) and angular rate
        (rad/s, inertial, Earth rate included) in body axes.
    accel_drift, gyro_drift
        (K, N) the realised bias drift of each sample (random walk plus Gauss-Markov,
        :meth:`~imukit.sim.NoiseModel.sample_parts`), output units: the bias of sample
        k is the cluster ``b`` plus row k (docs/model.md section 4: a field fit's ``b``
        is its mean over the samples fitted; the truth file's ``bias_by_sample``,
        :func:`imukit.sim.write_truth`); None when the noise has no drift.
    """

    scenario: str
    truth: ImuTruth
    environment: Environment
    rate_hz: float
    seed: int
    t: FloatArray
    accel: FloatArray
    gyro: FloatArray
    true_accel: FloatArray
    true_gyro: FloatArray
    # Injected sensor faults (imukit.sim.faults), JSON-ready, recorded in the truth.
    faults: tuple[dict[str, Any], ...] = field(default=(), kw_only=True)
    accel_drift: FloatArray | None = field(default=None, kw_only=True)
    gyro_drift: FloatArray | None = field(default=None, kw_only=True)

    def known(self) -> dict[str, Any]:
        """The scenario's known inputs, JSON-ready (overridden per scenario)."""
        return {}

    def csv_columns(self) -> tuple[str, ...]:
        """The CSV header: t,ax,ay,az,gx,gy,gz, or t,a1..aN,g1..gN for a redundant cluster."""
        na, ng = self.accel.shape[1], self.gyro.shape[1]
        if na == 3 and ng == 3:
            return ("t", "ax", "ay", "az", "gx", "gy", "gz")
        return ("t", *(f"a{i + 1}" for i in range(na)), *(f"g{i + 1}" for i in range(ng)))

    def truth_dict(self) -> dict[str, Any]:
        """Everything a truth JSON holds: format, scenario, site, IMU truth, known inputs."""
        return {
            "format": TRUTH_FORMAT,
            "version": TRUTH_VERSION,
            "scenario": self.scenario,
            "seed": self.seed,
            "rate_hz": self.rate_hz,
            "n_samples": int(self.t.shape[0]),
            "csv_columns": ",".join(self.csv_columns()),
            "units": {
                "t": "s",
                "accel": self.truth.accelerometer.unit,
                "gyro": self.truth.gyroscope.unit,
            },
            "environment": self.environment.to_dict(),
            "imu": self.truth.to_dict(),
            "known": self.known(),
            **({"faults": list(self.faults)} if self.faults else {}),
        }


def _ranges(ranges: IntArray) -> list[list[int]]:
    return [[int(a), int(b)] for a, b in ranges]


def _orientation_dict(r: Rotation) -> dict[str, Any]:
    return {
        "orientations_body_to_enu_matrix": r.as_matrix().tolist(),
        "orientations_body_to_enu_quaternion_xyzw": r.as_quat().tolist(),
    }


@dataclass(frozen=True, eq=False)
class TumbleResult(Simulation):
    """A static multi-position test; positions one after another (transitions
    are not simulated: use :func:`handheld` for that).

    Attributes
    ----------
    orientations
        The P known orientations (body to ENU).
    ranges
        (P, 2) sample index range ``[start, stop)`` of each position.
    position
        (K,) index of the position of each sample.
    specific_force, angular_rate
        (P, 3) the known inputs of each position (m/s^2, rad/s, body axes).
    accel_mean, gyro_mean
        (P, N) per-position means of the outputs.
    """

    orientations: Rotation
    ranges: IntArray
    position: IntArray
    specific_force: FloatArray
    angular_rate: FloatArray
    accel_mean: FloatArray
    gyro_mean: FloatArray

    def known(self) -> dict[str, Any]:
        """Known positions: orientations, sample ranges, known inputs."""
        return {
            "positions": len(self.orientations),
            "duration_s": float(self.ranges[0, 1] - self.ranges[0, 0]) / self.rate_hz,
            "ranges": _ranges(self.ranges),
            "ranges_note": "sample index ranges [start, stop) into the CSV rows",
            **_orientation_dict(self.orientations),
            "specific_force_m_s2": self.specific_force.tolist(),
            "angular_rate_rad_s": self.angular_rate.tolist(),
        }


@dataclass(frozen=True, eq=False)
class RateTableResult(Simulation):
    """A rate-table run: segments at constant table rate about a vertical axis.

    Attributes
    ----------
    axes
        (S, 3) body unit vector mounted along the table's (vertical, upward)
        spin axis in each segment.
    table_rates
        (S,) table rate of each segment, rad/s (positive: counter-clockwise
        seen from above).
    mounts
        The S orientations (body to ENU) at the start of each segment.
    ranges
        (S, 2) sample index ranges ``[start, stop)``.
    segment
        (K,) segment index of each sample.
    specific_force
        (S, 3) the known specific force of each segment, m/s^2 (constant).
    angular_rate
        (S, 3) mean of the known angular rate over each segment, rad/s
        (``table_rate * axis`` plus the Earth rate, whose horizontal part turns
        with the table).
    accel_mean, gyro_mean
        (S, N) per-segment means of the outputs.
    """

    axes: FloatArray
    table_rates: FloatArray
    mounts: Rotation
    ranges: IntArray
    segment: IntArray
    specific_force: FloatArray
    angular_rate: FloatArray
    accel_mean: FloatArray
    gyro_mean: FloatArray

    def known(self) -> dict[str, Any]:
        """Known segments: axes, table rates, mounts, ranges, mean inputs."""
        mounts = _orientation_dict(self.mounts)
        return {
            "segments": len(self.table_rates),
            "duration_s": float(self.ranges[0, 1] - self.ranges[0, 0]) / self.rate_hz,
            "ranges": _ranges(self.ranges),
            "ranges_note": "sample index ranges [start, stop) into the CSV rows",
            "axes_body": self.axes.tolist(),
            "table_rates_rad_s": self.table_rates.tolist(),
            "table_axis_enu": [0.0, 0.0, 1.0],
            "mounts_body_to_enu_matrix": mounts["orientations_body_to_enu_matrix"],
            "mounts_body_to_enu_quaternion_xyzw": mounts[
                "orientations_body_to_enu_quaternion_xyzw"
            ],
            "specific_force_m_s2": self.specific_force.tolist(),
            "mean_angular_rate_rad_s": self.angular_rate.tolist(),
        }


@dataclass(frozen=True, eq=False)
class HandheldResult(Simulation):
    """A hand-held session: rests joined by smooth rotations about the IMU origin.

    Attributes
    ----------
    orientations
        The R rest orientations (body to ENU); the first is the initial rest.
    rests
        (R, 2) sample index ranges ``[start, stop)`` of the rests.
    rotations
        (R - 1, 2) sample index ranges of the rotations between rest i and i + 1.
    rotvecs
        (R - 1, 3) body-frame rotation vector ``phi_i`` (rad) of each rotation:
        ``R(t) = R_i Exp(s(t) phi_i)`` with ``s`` the minimum-jerk profile, so
        the body rate is exactly ``s'(t) phi_i``.
    static
        (K,) True at rest samples.
    specific_force, angular_rate
        (R, 3) the nominal inputs of each rest (m/s^2, rad/s, body axes; with tremor
        the true ones wobble about them, see ``true_accel``, ``true_gyro``).
    tremor, tremor_band
        RMS tremor rate per axis in the later rests (rad/s, 0: none) and its band (Hz).
    """

    orientations: Rotation
    rests: IntArray
    rotations: IntArray
    rotvecs: FloatArray
    static: np.ndarray[Any, np.dtype[np.bool_]]
    specific_force: FloatArray
    angular_rate: FloatArray
    tremor: float = 0.0
    tremor_band: tuple[float, float] = DEFAULT_TREMOR_BAND_HZ

    def known(self) -> dict[str, Any]:
        """Known rests and rotations."""

        def seconds(r: IntArray) -> float:
            return float(r[1] - r[0]) / self.rate_hz

        return {
            "initial_rest_s": seconds(self.rests[0]),
            "rest_s": seconds(self.rests[1]) if len(self.rests) > 1 else None,
            "rotation_s": seconds(self.rotations[0]) if len(self.rotations) else None,
            "rests": _ranges(self.rests),
            "rotations": _ranges(self.rotations),
            "ranges_note": "sample index ranges [start, stop) into the CSV rows",
            **_orientation_dict(self.orientations),
            "rotvecs_body_rad": self.rotvecs.tolist(),
            "rotation_profile": "minimum jerk s(u) = 10u^3 - 15u^4 + 6u^5, u in [0, 1)",
            "specific_force_m_s2": self.specific_force.tolist(),
            "angular_rate_rad_s": self.angular_rate.tolist(),
            "tremor_rms_rad_s": self.tremor,
            "tremor_band_hz": list(self.tremor_band),
        }


# Helpers ---------------------------------------------------------------------


def _seed(seed: int) -> tuple[np.random.Generator, np.random.Generator]:
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer) or seed < 0:
        raise BadInputError(f"seed must be an integer >= 0; got {seed!r}")
    geometry, noise = np.random.SeedSequence(int(seed)).spawn(2)
    return np.random.default_rng(geometry), np.random.default_rng(noise)


def _samples(name: str, duration_s: float, rate_hz: float) -> int:
    d = finite_scalar(name, duration_s)
    n = round(d * rate_hz)
    if n < 1:
        raise BadInputError(f"{name} must give at least one sample at {rate_hz} Hz; got {d} s")
    return int(n)


def _rate(rate_hz: float) -> float:
    r = finite_scalar("rate_hz", rate_hz)
    if r <= 0:
        raise BadInputError(f"rate_hz must be > 0 (samples per second); got {r}")
    return r


def _measure(
    truth: ImuTruth,
    true_accel: FloatArray,
    true_gyro: FloatArray,
    rate_hz: float,
    rng: np.random.Generator,
) -> tuple[FloatArray, FloatArray, dict[str, Any]]:
    """The outputs of both sensors and their realised drift (``accel_drift``,
    ``gyro_drift`` of :class:`Simulation`, output units, None without drift); the draws
    are those :meth:`SensorTruth.output` makes (:meth:`NoiseModel.sample_parts` gives
    the same numbers apart), so keeping the drift changes no output.
    """
    outputs: list[FloatArray] = []
    drifts: dict[str, Any] = {}
    for name, s, z in (
        ("accel_drift", truth.accelerometer, true_accel),
        ("gyro_drift", truth.gyroscope, true_gyro),
    ):
        drifts[name] = None
        if s.noise.is_zero:
            outputs.append(s.output(z, rate_hz=rate_hz, rng=rng, specific_force=true_accel))
            continue
        white, drift = s.noise.sample_parts(rate_hz, z.shape[0], s.model.cluster.M.shape[0], rng)
        outputs.append(s.output(z, rate_hz=rate_hz, specific_force=true_accel, noise=white + drift))
        if np.any(drift):
            drifts[name] = drift * np.linalg.norm(s.model.cluster.M, axis=1)
    return outputs[0], outputs[1], drifts


def _means(x: FloatArray, ranges: IntArray) -> FloatArray:
    return np.array([x[a:b].mean(axis=0) for a, b in ranges])


def _check_truth(truth: ImuTruth) -> None:
    if not isinstance(truth, ImuTruth):
        raise BadInputError(
            f"truth must be an imukit.sim.ImuTruth (e.g. ImuTruth.mems(seed=0)); got "
            f"{type(truth).__name__}"
        )


# Scenarios -------------------------------------------------------------------


def tumble(
    truth: ImuTruth,
    positions: int | Rotation = 6,
    *,
    duration_s: float = 2.0,
    rate_hz: float = DEFAULT_RATE_HZ,
    latitude: float = DEFAULT_LATITUDE,
    height: float = 0.0,
    g: float | None = None,
    seed: int = 0,
) -> TumbleResult:
    """Static multi-position (tumble) test at known orientations.

    Parameters
    ----------
    truth
        The IMU (:class:`ImuTruth`).
    positions
        6, 12 or 24 for the standard sets of :mod:`imukit.sim.orientations`
        (six faces; faces plus edges; the cube group); any other integer N >= 1
        for N random orientations drawn with ``seed``; or a ``Rotation`` of the
        known orientations (body to ENU).
    duration_s
        Time at each position, s.
    rate_hz
        Sample rate, Hz.
    latitude, height
        Site: latitude (deg; Earth rate, and normal gravity unless ``g`` is
        given) and ellipsoidal height (m). ``latitude_deg`` and ``height_m`` are
        their deprecated names.
    g
        Local gravity, m/s^2 (default: WGS-84 normal gravity at the site).
    seed
        Seed of the random orientations and of the noise.

    Returns
    -------
    TumbleResult
        Raw samples (K = P * round(duration_s * rate_hz)), per-position means
        and the known inputs.
    """
    _check_truth(truth)
    rate = _rate(rate_hz)
    n = _samples("duration_s", duration_s, rate)
    geo, rng = _seed(seed)
    if isinstance(positions, Rotation):
        orient = positions if not positions.single else Rotation.concatenate([positions])
    elif isinstance(positions, int | np.integer) and not isinstance(positions, bool):
        if positions < 1:
            raise BadInputError(f"positions must be >= 1 (6, 12, 24 or N random); got {positions}")
        orient = _orient.standard(int(positions), geo)
    else:
        raise BadInputError(
            f"positions must be 6, 12, 24, a count N of random orientations or a "
            f"scipy Rotation; got {positions!r}"
        )
    env = Environment.at(latitude, height, g)
    p = len(orient)
    inv = orient.inv()
    f = inv.apply(env.specific_force_enu).reshape(p, 3)
    w = inv.apply(env.earth_rate_enu).reshape(p, 3)
    position = np.repeat(np.arange(p, dtype=np.int64), n)
    true_accel, true_gyro = f[position], w[position]
    accel, gyro, drifts = _measure(truth, true_accel, true_gyro, rate, rng)
    starts = np.arange(p, dtype=np.int64) * n
    ranges = np.column_stack([starts, starts + n])
    return TumbleResult(
        scenario="tumble",
        truth=truth,
        environment=env,
        rate_hz=rate,
        seed=int(seed),
        t=np.arange(p * n) / rate,
        accel=accel,
        gyro=gyro,
        true_accel=true_accel,
        true_gyro=true_gyro,
        **drifts,
        orientations=orient,
        ranges=ranges,
        position=position,
        specific_force=f,
        angular_rate=w,
        accel_mean=_means(accel, ranges),
        gyro_mean=_means(gyro, ranges),
    )


DEFAULT_TABLE_RATES_RAD_S = tuple(math.radians(r) for r in (-200.0, -50.0, 50.0, 200.0))
"""Default table rates, rad/s: +/-50 and +/-200 deg/s (well inside +/-2000 deg/s,
large enough for scale factors, two magnitudes to expose nonlinearity)."""


def rate_table(
    truth: ImuTruth,
    rates_rad_s: Any = DEFAULT_TABLE_RATES_RAD_S,
    axes: Any = None,
    *,
    duration_s: float = 5.0,
    rate_hz: float = DEFAULT_RATE_HZ,
    latitude: float = DEFAULT_LATITUDE,
    height: float = 0.0,
    g: float | None = None,
    seed: int = 0,
) -> RateTableResult:
    """Rate-table run: for each body axis mounted up along the vertical table
    axis, spin at each of the given rates.

    The table turns about ENU up, ``R(t) = Rz(rate (t - t0)) R_mount``, so the
    body rate is ``rate * axis + R(t)^T omega_ie`` exactly, and the specific
    force ``R_mount^T [0, 0, g]`` is constant. Each segment starts at table
    angle 0; spin-up and spin-down are not simulated.

    Parameters
    ----------
    truth
        The IMU.
    rates_rad_s
        Table rates, rad/s, (R,) (sign: counter-clockwise seen from above).
    axes
        (A, 3) body unit vectors to mount up, default +x, +y, +z.
    duration_s
        Time at each (axis, rate) segment, s.
    rate_hz, latitude, height, g, seed
        As in :func:`tumble`.

    Returns
    -------
    RateTableResult
        S = A * R segments, axis-major (all rates about axes[0] first).
    """
    _check_truth(truth)
    rate = _rate(rate_hz)
    n = _samples("duration_s", duration_s, rate)
    _, rng = _seed(seed)
    rates = np.atleast_1d(as_float_array("rates_rad_s", rates_rad_s, allow_nan=False))
    if rates.ndim != 1 or rates.size == 0:
        raise BadInputError(
            f"rates_rad_s must be a non-empty (R,) list of rad/s; got {rates.shape}"
        )
    if likely_gyro_unit(np.abs(rates), context="table")[0] == "deg/s":
        fastest = float(np.max(np.abs(rates)))
        warnings.warn(
            f"rates_rad_s holds {fastest:g} rad/s ({math.degrees(fastest):.0f} deg/s), beyond "
            "any rate table: were deg/s passed? Convert with numpy.radians.",
            UserWarning,
            stacklevel=2,
        )
    ax = np.eye(3) if axes is None else as_float_array("axes", axes, allow_nan=False)
    ax = np.atleast_2d(ax)
    if ax.ndim != 2 or ax.shape[1] != 3 or ax.shape[0] == 0:
        raise BadInputError(f"axes must be (A, 3) body unit vectors; got {ax.shape}")
    norms = np.linalg.norm(ax, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-9):
        raise BadInputError("axes must be unit vectors (normalise them)")
    env = Environment.at(latitude, height, g)
    seg_axes = np.repeat(ax, rates.size, axis=0)
    seg_rates = np.tile(rates, ax.shape[0])
    s = seg_rates.size
    mounts = _orient.from_up_directions(seg_axes)
    tau = np.arange(n) / rate
    segment = np.repeat(np.arange(s, dtype=np.int64), n)
    true_accel = np.empty((s * n, 3))
    true_gyro = np.empty((s * n, 3))
    for i in range(s):
        table = Rotation.from_rotvec(np.outer(seg_rates[i] * tau, [0.0, 0.0, 1.0]))
        inv = (table * mounts[i]).inv()
        rows = slice(i * n, (i + 1) * n)
        true_accel[rows] = inv.apply(env.specific_force_enu)
        true_gyro[rows] = seg_rates[i] * seg_axes[i] + inv.apply(env.earth_rate_enu)
    accel, gyro, drifts = _measure(truth, true_accel, true_gyro, rate, rng)
    starts = np.arange(s, dtype=np.int64) * n
    ranges = np.column_stack([starts, starts + n])
    return RateTableResult(
        scenario="rate-table",
        truth=truth,
        environment=env,
        rate_hz=rate,
        seed=int(seed),
        t=np.arange(s * n) / rate,
        accel=accel,
        gyro=gyro,
        true_accel=true_accel,
        true_gyro=true_gyro,
        **drifts,
        axes=seg_axes,
        table_rates=seg_rates,
        mounts=mounts,
        ranges=ranges,
        segment=segment,
        specific_force=_means(true_accel, ranges),
        angular_rate=_means(true_gyro, ranges),
        accel_mean=_means(accel, ranges),
        gyro_mean=_means(gyro, ranges),
    )


def handheld(
    truth: ImuTruth,
    poses: int | Rotation = 12,
    *,
    initial_rest_s: float = 10.0,
    rest_s: float = 3.0,
    rotation_s: float = 2.0,
    rate_hz: float = DEFAULT_RATE_HZ,
    latitude: float = DEFAULT_LATITUDE,
    height: float = 0.0,
    g: float | None = None,
    seed: int = 0,
    tremor: float = 0.0,
    tremor_band: tuple[float, float] = DEFAULT_TREMOR_BAND_HZ,
) -> HandheldResult:
    """Hand-held calibration session: an initial rest, then rests in many poses
    joined by smooth rotations.

    The rotation from rest pose ``R_a`` to ``R_b`` is ``R(t) = R_a Exp(s(t) phi)``
    with ``phi = log(R_a^T R_b)`` (body frame, |phi| <= pi) and the minimum-jerk
    profile ``s`` over ``rotation_s``: the body rate is exactly ``s'(t) phi``,
    zero at both ends, so the gyroscope senses ``s'(t) phi + R(t)^T omega_ie``
    and the accelerometer ``R(t)^T [0, 0, g]`` (rotation about the IMU origin).

    Parameters
    ----------
    truth
        The IMU.
    poses
        Number of rest poses after the initial rest (the initial pose is level,
        z up, at a random heading; the others are :func:`orientations.spread`,
        well spread gravity directions at random headings), or a ``Rotation`` of
        all rest orientations, initial one first.
    initial_rest_s, rest_s, rotation_s
        Durations of the initial rest, of every later rest, of every rotation, s.
    rate_hz, latitude, height, g, seed
        As in :func:`tumble`.
    tremor, tremor_band
        Hand tremor in every rest after the initial one (that one lies on a support):
        RMS angular rate per axis, rad/s (a hand: a few mrad/s), band (low, high), Hz
        (:func:`imukit.sim.motion.hand_tremor`; its own random stream from ``seed``).

    Returns
    -------
    HandheldResult
        The time series, the rest and rotation sample ranges and the known inputs.
    """
    _check_truth(truth)
    rate = _rate(rate_hz)
    n0 = _samples("initial_rest_s", initial_rest_s, rate)
    n_rest = _samples("rest_s", rest_s, rate)
    n_rot = _samples("rotation_s", rotation_s, rate)
    geo, rng = _seed(seed)
    check_tremor(tremor, tremor_band, rate)
    hand = np.random.default_rng(np.random.SeedSequence(int(seed)).spawn(3)[2])
    if isinstance(poses, Rotation):
        orient = poses if not poses.single else Rotation.concatenate([poses])
    elif isinstance(poses, int | np.integer) and not isinstance(poses, bool):
        if poses < 1:
            raise BadInputError(
                f"poses must be >= 1 rest poses after the initial rest; got {poses}"
            )
        first = Rotation.from_rotvec([0.0, 0.0, geo.uniform(-math.pi, math.pi)])
        orient = Rotation.concatenate([first, _orient.spread(int(poses), geo)])
    else:
        raise BadInputError(f"poses must be a number of poses or a scipy Rotation; got {poses!r}")
    env = Environment.at(latitude, height, g)
    r_count = len(orient)
    lengths = [n0] + [n_rest] * (r_count - 1)
    k = n0 + (r_count - 1) * (n_rot + n_rest)
    true_accel = np.empty((k, 3))
    true_gyro = np.empty((k, 3))
    static = np.zeros(k, dtype=np.bool_)
    rests = np.empty((r_count, 2), dtype=np.int64)
    rotations = np.empty((r_count - 1, 2), dtype=np.int64)
    rotvecs = np.empty((r_count - 1, 3))
    u = np.arange(n_rot) / n_rot
    s, ds_du = minimum_jerk(u)
    ds_dt = ds_du * rate / n_rot  # s'(t) = ds/du / T with T = n_rot / rate
    f_rest = orient.inv().apply(env.specific_force_enu).reshape(r_count, 3)
    w_rest = orient.inv().apply(env.earth_rate_enu).reshape(r_count, 3)
    i = 0
    for j in range(r_count):
        if j > 0:
            phi = (orient[j - 1].inv() * orient[j]).as_rotvec()
            rotvecs[j - 1] = phi
            inv = (orient[j - 1] * Rotation.from_rotvec(np.outer(s, phi))).inv()
            rows = slice(i, i + n_rot)
            true_accel[rows] = inv.apply(env.specific_force_enu)
            true_gyro[rows] = np.outer(ds_dt, phi) + inv.apply(env.earth_rate_enu)
            rotations[j - 1] = (i, i + n_rot)
            i += n_rot
        rests[j] = (i, i + lengths[j])
        true_accel[i : i + lengths[j]] = f_rest[j]
        true_gyro[i : i + lengths[j]] = w_rest[j]
        if j > 0 and tremor > 0.0:
            true_accel[i : i + lengths[j]], true_gyro[i : i + lengths[j]] = trembling_rest(
                f_rest[j], w_rest[j], lengths[j], rate, tremor, hand, tremor_band
            )
        static[i : i + lengths[j]] = True
        i += lengths[j]
    accel, gyro, drifts = _measure(truth, true_accel, true_gyro, rate, rng)
    return HandheldResult(
        scenario="handheld",
        truth=truth,
        environment=env,
        rate_hz=rate,
        seed=int(seed),
        t=np.arange(k) / rate,
        accel=accel,
        gyro=gyro,
        true_accel=true_accel,
        true_gyro=true_gyro,
        **drifts,
        orientations=orient,
        rests=rests,
        rotations=rotations,
        rotvecs=rotvecs,
        static=static,
        specific_force=f_rest,
        angular_rate=w_rest,
        tremor=float(tremor),
        tremor_band=(float(tremor_band[0]), float(tremor_band[1])),
    )
