"""Diagnostics of a field calibration: what the data shows and what to do about it.

:func:`diagnose` looks at the rests (how many, how spread over the sphere), the
motions (which axes were turned about, how far), the residuals per rest and per
motion, and the parameters the data leaves poorly determined, and says each in
a sentence with the remedy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    from imukit.calibrate.field import FieldCalibration

Level = Literal["info", "warning"]


@dataclass(frozen=True)
class Diagnostic:
    """One finding: ``level`` (``"info"`` or ``"warning"``), ``code`` and ``message``."""

    level: Level
    code: str
    message: str

    def __str__(self) -> str:
        return f"{self.level}: {self.message}"


def sphere_coverage(u: np.ndarray) -> tuple[float, float]:
    """How well unit vectors (K, 3) cover the sphere.

    Returns the smallest eigenvalue of their scatter ``mean(u u^T)`` (1/3 for a
    perfectly spread set, 0 when all lie in a plane) and the largest angle, deg,
    from any of the 26 cube directions to its nearest rest (a hole in the coverage).
    """
    scatter = u.T @ u / max(len(u), 1)
    lam = float(np.linalg.eigvalsh(scatter)[0])
    dirs = np.array(
        [
            (i, j, k)
            for i in (-1, 0, 1)
            for j in (-1, 0, 1)
            for k in (-1, 0, 1)
            if (i, j, k) != (0, 0, 0)
        ],
        dtype=float,
    )
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    hole = float(np.degrees(np.max(np.arccos(np.clip(np.max(dirs @ u.T, axis=1), -1, 1)))))
    return lam, hole


def diagnose(result: FieldCalibration) -> list[Diagnostic]:
    """Findings on a :class:`~imukit.calibrate.field.FieldCalibration`, most important first."""
    out: list[Diagnostic] = []
    st = result.statics
    acc = result.accelerometer_fit
    k = st.count
    if k < 15:
        out.append(Diagnostic("warning", "few-rests", f"found {k} rests; 15 or more recommended"))
    else:
        out.append(Diagnostic("info", "rests", f"found {k} rests"))
    if st.n_saturated:
        out.append(
            Diagnostic(
                "warning",
                "saturated",
                f"{st.n_saturated} saturated samples excluded; keep motions gentler or use a "
                "larger range",
            )
        )
    if len(st.gaps):
        out.append(
            Diagnostic(
                "warning",
                "gaps",
                f"{len(st.gaps)} gaps in time; rests and motions across them were not used",
            )
        )
    cal = acc.calibration
    lam, hole = sphere_coverage(acc.directions)
    if lam < 0.05:
        out.append(
            Diagnostic(
                "warning",
                "coverage",
                f"rests cover the sphere poorly (smallest scatter eigenvalue {lam:.3f} of 0.333); "
                "add poses with each axis up and down and in between",
            )
        )
    elif hole > 60.0:
        out.append(
            Diagnostic(
                "info",
                "coverage",
                f"largest gap in gravity directions {hole:.0f} deg; a few more poses there "
                "would help",
            )
        )
    out.append(Diagnostic("info", "units", acc.unit_message))
    res = acc.norm_residuals
    worst = int(np.argmax(np.abs(res / acc.norm_std)))
    out.append(
        Diagnostic(
            "info",
            "accel-residuals",
            f"accelerometer: RMS of |a| - g over the rests "
            f"{1e3 * math.sqrt(np.mean(res**2)):.3g} mm/s^2; worst rest {worst} "
            f"({1e3 * res[worst]:.3g} mm/s^2, {res[worst] / acc.norm_std[worst]:.1f} sigma)",
        )
    )
    if acc.covariance_scale > 1.0:
        out.append(
            Diagnostic(
                "warning",
                "accel-scatter",
                f"accelerometer rests scatter {math.sqrt(acc.covariance_scale):.2g}x more than the "
                "noise explains (hand tremor, temperature, nonlinearity); std inflated to match; "
                "rest on a firm surface",
            )
        )
    rel = _relative_std(cal.M, cal.std_M)
    if rel > 0.01:
        out.append(
            Diagnostic(
                "warning",
                "accel-poorly-determined",
                f"accelerometer scale factors uncertain to {100 * rel:.2g} % (1 sigma); add rests",
            )
        )
    gy = result.gyroscope_fit
    if gy is None:
        return out
    out.append(Diagnostic("info", "gyro-units", gy.unit_message))
    out.append(Diagnostic("info", "g-sensitivity", gy.g_sensitivity_message))
    deg = np.degrees(gy.turned)
    names = "xyz"
    for i in range(3):
        if deg[i] < 90.0:
            out.append(
                Diagnostic(
                    "warning",
                    "no-turn",
                    f"turned only {deg[i]:.0f} deg in total about {names[i]}: the {names[i]} gyro "
                    f"scale is poorly determined; turn about {names[i]} (with {names[i]} "
                    "horizontal) between rests",
                )
            )
    out.append(
        Diagnostic(
            "info",
            "turns",
            "total turn about x, y, z: " + ", ".join(f"{d:.0f}" for d in deg) + " deg",
        )
    )
    ang = np.degrees(np.linalg.norm(gy.motion_residuals, axis=1))
    out.append(
        Diagnostic(
            "info",
            "gyro-residuals",
            f"gyroscope: RMS gravity-direction error over {len(ang)} motions "
            f"{math.sqrt(np.mean(ang**2)):.3g} deg; "
            f"worst motion {int(np.argmax(ang))} ({np.max(ang):.3g} deg)",
        )
    )
    if gy.dropped_motions:
        out.append(
            Diagnostic(
                "warning",
                "dropped-motions",
                f"{len(gy.dropped_motions)} motions not used (a gap or saturated sample "
                "inside, or a residual far beyond the others)",
            )
        )
    if gy.covariance_scale > 1.0:
        out.append(
            Diagnostic(
                "warning",
                "gyro-scatter",
                f"motion residuals {math.sqrt(gy.covariance_scale):.2g}x larger than the noise "
                "explains (timing jitter, vibration, bias drift); std inflated to match",
            )
        )
    grel = _relative_std(gy.calibration.M, gy.calibration.std_M)
    if grel > 0.01:
        out.append(
            Diagnostic(
                "warning",
                "gyro-poorly-determined",
                f"gyroscope scale factors uncertain to {100 * grel:.2g} % (1 sigma); add motions "
                "about every axis",
            )
        )
    return out


def _relative_std(m: np.ndarray, std: np.ndarray) -> float:
    return float(np.max(np.diag(std) / np.abs(np.diag(m))))
