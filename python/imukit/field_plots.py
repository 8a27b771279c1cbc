"""Plots of a field calibration: the static intervals over the statistic they came
from, and the residuals per rest and per motion. matplotlib is imported on use (an
optional dependency, ``pip install imukit[plot]``) and draws on the Agg canvas (no
pyplot, no GUI); PNGs are written atomically.
"""

from __future__ import annotations

from os import PathLike
from typing import Any

import numpy as np

from imukit._arrays import FloatArray
from imukit.calibrate.field import FieldCalibration
from imukit.statics import StaticIntervals


def _figure(rows: int) -> tuple[Any, Any]:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure
    except ImportError as exc:  # pragma: no cover - depends on the environment
        raise ImportError(
            "plots need matplotlib (a dependency of imukit): pip install matplotlib"
        ) from exc
    fig = Figure(figsize=(10, 3.2 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    return fig, fig.subplots(rows, 1, squeeze=False)[:, 0]


def _save(fig: Any, path: str | PathLike[str]) -> None:
    from imukit.io.atomic import atomic_path

    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=110)


def plot_static_intervals(
    t: FloatArray, accel: FloatArray, statics: StaticIntervals, path: str | PathLike[str]
) -> None:
    """PNG: accelerometer axes with the rests shaded, and the statistic with its threshold."""
    fig, (ax0, ax1) = _figure(2)
    for c, name in enumerate("xyz"):
        ax0.plot(t, accel[:, c], lw=0.7, label=f"a{name}")
    for s, e in statics.intervals:
        for ax in (ax0, ax1):
            ax.axvspan(t[s], t[e - 1], color="tab:green", alpha=0.15, lw=0)
    ax0.set_ylabel("raw accelerometer")
    ax0.legend(loc="upper right", ncols=3)
    ax0.set_title(f"{statics.count} rests (shaded)")
    stat = np.where(np.isfinite(statics.statistic), statics.statistic, np.nan)
    ax1.semilogy(t, np.clip(stat, 1e-3, None), lw=0.7, color="k", label="statistic")
    ax1.axhline(statics.threshold, color="tab:red", ls="--", label="threshold")
    ax1.set_xlabel("time, s")
    ax1.set_ylabel("window variance / rest level")
    ax1.legend(loc="upper right")
    _save(fig, path)


def plot_field_residuals(result: FieldCalibration, path: str | PathLike[str]) -> None:
    """PNG: ``|a| - g`` per rest with its 1-sigma band, and the direction error per motion."""
    rows = 2 if result.gyroscope is not None else 1
    fig, axes = _figure(rows)
    acc = result.accelerometer_fit
    k = np.arange(len(acc.norm_residuals))
    axes[0].errorbar(k, 1e3 * acc.norm_residuals, yerr=1e3 * acc.norm_std, fmt="o", ms=3)
    axes[0].axhline(0, color="k", lw=0.5)
    axes[0].set_xlabel("rest")
    axes[0].set_ylabel("|a| - g, mm/s^2")
    axes[0].set_title("accelerometer residual per rest (1-sigma from the noise)")
    if result.gyroscope_fit is not None:
        ang = np.degrees(np.linalg.norm(result.gyroscope_fit.motion_residuals, axis=1))
        axes[1].bar(np.arange(len(ang)), ang, color="tab:orange")
        axes[1].set_xlabel("motion")
        axes[1].set_ylabel("gravity direction error, deg")
        axes[1].set_title("gyroscope residual per motion")
    _save(fig, path)
