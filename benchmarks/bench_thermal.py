"""Benchmark rows of the temperature issue: the thermal fit of 1e6 samples
(target under 0.2 s; numpy's per-sample polyfit of the same data as the peer),
compensation with temperature (with and without a thermal lag) against the same
compensation without it (target at most 1.5x), and the pan_tvac hold-out RMS
against the autopilots' cubic.

Every pass is printed with its absolute time and the ratio. The plain pass is
memory-bound (a numpy copy of the same array is printed beside it, the floor):
a pass with temperature reads 4/3 of its bytes and writes a flag per sample, so
about 1.3x is the floor of the ratio. A lagged model also reads the time stamps
(5/3 of the bytes, ~1.4x) and adds the die temperature's recurrence from sample
to sample: the core runs it by a scan (each step composed with the seven before
it, one multiply-add per eight samples left in the chain), which halved the
lagged reading's time against the sample-by-sample chain of four operations.

``python benchmarks/bench_thermal.py [--reference DIR] [--rounds N]`` prints the
same figures, medians of N rounds, and with ``--reference`` those of another
tree measured in the same rounds (alternating, each in a process of its own): a
tree whose ``python/`` holds an older imukit with its built extension, e.g. a
worktree at commit 09091d3::

    nice /work/tools/py /work/wt/perf python benchmarks/bench_thermal.py \\
        --reference /work/wt/base --rounds 5
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np

from imukit import ClusterModel
from imukit.calibrate import thermal
from imukit.sim.thermal import chamber_cycle, mems_truth, static_soak
from imukit.thermal.holdout import holdout
from timing import best_of


def _paired(
    with_t: Callable[[], object], without: Callable[[], object], repeat: int = 7
) -> dict[str, float]:
    """Best wall and thread-CPU time of each, the two calls alternated so that
    a change of the machine's load hits both alike (the machine is shared: the
    CPU time is the work itself, the wall time adds the waiting).
    """
    best = {"wall_with": np.inf, "wall_without": np.inf, "cpu_with": np.inf, "cpu_without": np.inf}
    for _ in range(repeat):
        for name, fn in (("with", with_t), ("without", without)):
            w0, c0 = time.perf_counter(), time.thread_time()
            fn()
            best["wall_" + name] = min(best["wall_" + name], time.perf_counter() - w0)
            best["cpu_" + name] = min(best["cpu_" + name], time.thread_time() - c0)
    return best


K_FIT = 1_000_000
K_APPLY = 5_000_000
HERE = Path(__file__).resolve().parent

PASSES = {
    "compensate": (
        "compensate 5e6x3 with temperature (b cubic, M linear) vs without",
        "ratio <= 1.5 (memory floor ~1.3)",
        "compensate 5e6x3 (b cubic, M linear)",
    ),
    "lagged": (
        "compensate 5e6x3 with a lagged temperature model vs without",
        "ratio <= 1.5 (reads t too, and a recurrence: informative)",
        "compensate 5e6x3 lagged",
    ),
    "apply": (
        "io.apply_calibration 1e6 gyro samples, with temperature model vs without",
        "ratio <= 1.5",
        "apply_calibration 1e6",
    ),
}
"""The paired figures: their row title, target and short name."""


def figures() -> dict[str, float]:
    """Every timed figure, s: the fit, the numpy copy, and for each of
    :data:`PASSES` ``{name}_{wall|cpu}_{with|without}``.
    """
    out = _fit_figures()
    out.update(_apply_figures())
    out.update(_apply_file_figures())
    return out


def rows() -> list[dict[str, object]]:
    f = figures()
    return _fit_rows(f) + _pass_rows(f) + _pan_tvac_rows()


def _fit_figures() -> dict[str, float]:
    truth = mems_truth("gyroscope", reference=20.0, seed=1)
    prof = chamber_cycle(K_FIT / 100.0, 100.0, unevenness=0.5)
    run = static_soak(prof, truth, np.zeros(3), sigma=1e-3, seed=1)

    def ours() -> object:
        return thermal(run.t, run.temperature, run.z_out, kind="gyroscope", reference=20.0)

    def peer() -> object:
        x = run.temperature - 20.0
        return np.polynomial.polynomial.polyfit(x, run.z_out, 3)

    cpu = np.inf
    for _ in range(3):
        c0 = time.thread_time()
        ours()
        cpu = min(cpu, time.thread_time() - c0)
    return {"fit": best_of(ours), "fit_cpu": cpu, "polyfit": best_of(peer)}


def _fit_rows(f: dict[str, float]) -> list[dict[str, object]]:
    return [
        {
            "figure": "calibrate.thermal 1e6x3 (bands, covariance, hysteresis) vs numpy polyfit",
            "imukit": f["fit"],
            "reference": f["polyfit"],
            "ratio": f["fit"] / f["polyfit"],
            "unit": "s (ratio = imukit/polyfit)",
            "target": "imukit < 0.2 s",
        }
    ]


def _pass_rows(f: dict[str, float]) -> list[dict[str, object]]:
    rows: list[dict[str, object]] = [
        {
            "figure": "numpy copy of the 5e6x3 samples (the memory floor of the plain pass)",
            "imukit": f["compensate_cpu_without"],
            "reference": f["copy"],
            "ratio": f["compensate_cpu_without"] / f["copy"],
            "unit": "s thread CPU (ratio = plain pass/copy)",
            "target": "(informative)",
        }
    ]
    for name, (title, target, _) in PASSES.items():
        for key, clock in (("wall", "wall"), ("cpu", "thread CPU")):
            w, wo = f[f"{name}_{key}_with"], f[f"{name}_{key}_without"]
            rows.append(
                {
                    "figure": f"{title} ({clock})",
                    "imukit": w,
                    "reference": wo,
                    "ratio": w / wo,
                    "unit": "s (ratio = with/without)",
                    "target": target,
                }
            )
    return rows


def _store(name: str, best: dict[str, float]) -> dict[str, float]:
    return {f"{name}_{k}": v for k, v in best.items()}


def _apply_figures() -> dict[str, float]:
    truth = mems_truth("gyroscope", reference=20.0, seed=2)
    model = truth.__class__(
        truth.bias, truth.matrix, 20.0, -20.0, 60.0, kind="gyroscope"
    )  # q = 1: M(T) is inverted sample by sample
    rng = np.random.default_rng(0)
    z = rng.normal(size=(K_APPLY, 3))
    temp = rng.uniform(-30.0, 70.0, K_APPLY)
    cluster = ClusterModel(np.asarray(truth.matrix[0]), np.asarray(truth.bias[0]))
    copies = _paired(z.copy, z.copy)
    out = {"copy": min(copies["cpu_with"], copies["cpu_without"])}
    best = _paired(lambda: model.compensate(z, temp), lambda: cluster.compensate(z))
    out.update(_store("compensate", best))
    # The same with a thermal lag (tau = 30 s) at 200 Hz: the die temperature
    # is a recurrence from sample to sample (a scan in the core).
    lagged = replace(model, tau=30.0)
    t = np.arange(K_APPLY) * 0.005
    best = _paired(lambda: lagged.compensate(z, temp, t), lambda: cluster.compensate(z))
    out.update(_store("lagged", best))
    return out


def _apply_file_figures() -> dict[str, float]:
    """``imukit.calibration.stream.apply_calibration`` of one recording with a calibration file
    holding a temperature model against the same file without it (in a tree before
    the calibration package, e.g. 09091d3: ``imukit.io.apply``)."""
    from imukit.cli.calibrate_thermal import _at_reference
    from imukit.io import Recording

    try:
        from imukit.calibration.result import ImuCalibration
        from imukit.calibration.stream import apply_calibration
        from imukit.calibration.temperature import ThermalRecord
    except ImportError:  # an older tree (--reference)
        from imukit.calibration_file import ImuCalibration  # type: ignore[no-redef]
        from imukit.io.apply import apply_calibration  # type: ignore[no-redef]
        from imukit.thermal.record import ThermalRecord  # type: ignore[no-redef]

    truth = mems_truth("gyroscope", reference=20.0, seed=3)
    prof = chamber_cycle(K_FIT / 100.0, 100.0, unevenness=0.5)
    run = static_soak(prof, truth, np.zeros(3), sigma=1e-3, seed=3)
    fit = thermal(run.t, run.temperature, run.z_out, kind="gyroscope", reference=20.0)
    base = _at_reference(fit, Path("bench.csv"), "0" * 64)
    plain = ImuCalibration(gyroscope=base)
    with_t = ImuCalibration(gyroscope=base, temperature={"gyroscope": ThermalRecord.from_fit(fit)})
    rec = Recording(
        t=run.t,
        gyro=run.z_out,
        temperature=run.temperature + 273.15,
        units={"t": "s", "gyro": "rad/s", "temperature": "K"},
    )
    best = _paired(lambda: apply_calibration(with_t, rec), lambda: apply_calibration(plain, rec))
    return _store("apply", best)


def _pan_tvac_rows() -> list[dict[str, object]]:
    sys.path.insert(0, str(HERE.parent / "tests"))
    from support.realdata import TVC, load_pan_tvac

    if not TVC.exists():
        return []
    t, temp, gyro, burst = load_pan_tvac()
    result = holdout(t, temp, gyro, burst < 13, kind="gyroscope", temperature_unit="counts")
    out = []
    for i, axis in enumerate("xyz"):
        out.append(
            {
                "figure": f"pan_tvac gyro {axis}: bursts 14-25 compensated by a fit on 1-13, "
                f"RMS vs the autopilots' extrapolated cubic (clamped cubic "
                f"{result.cubic_clamped_rms[i]:.3g}; {result.clamped}/{result.held_out} "
                "samples below the fitted range, flagged)",
                "imukit": float(result.imukit_rms[i]),
                "reference": float(result.cubic_rms[i]),
                "ratio": float(result.imukit_rms[i] / result.cubic_rms[i]),
                "unit": "rad/s (ratio = imukit/cubic)",
                "target": "(informative)",
            }
        )
    return out


def _tree_figures(root: Path) -> dict[str, float]:
    """:func:`figures` of the tree ``root`` (its ``python/``), in a process of its own."""
    env = dict(os.environ, PYTHONPATH=str(root / "python"))
    done = subprocess.run(
        [sys.executable, __file__, "--worker"],
        env=env,
        cwd=root,
        check=True,
        capture_output=True,
        text=True,
    )
    figures: dict[str, float] = json.loads(done.stdout.splitlines()[-1])
    return figures


def _table(this: dict[str, float], ref: dict[str, float] | None) -> list[tuple[str, ...]]:
    """Rows: figure, this tree (s), the reference tree (s), this/reference."""
    table: list[tuple[str, ...]] = []

    def row(name: str, a: float, b: float | None, unit: str = "ms") -> None:
        scale = 1e3 if unit == "ms" else 1.0
        cells = [f"{a * scale:.4g}"]
        cells += ["-", "-"] if b is None else [f"{b * scale:.4g}", f"{a / b:.3g}"]
        if unit == "x":  # a ratio of ratios says nothing: its two values are the figure
            cells[-1] = "" if b is None else cells[-1]
        table.append((f"{name} [{unit}]", *cells))

    get = (lambda k: None) if ref is None else ref.get
    row("calibrate.thermal 1e6x3, wall", this["fit"], get("fit"))
    row("calibrate.thermal 1e6x3, thread CPU", this["fit_cpu"], get("fit_cpu"))
    row("numpy copy 5e6x3, thread CPU", this["copy"], get("copy"))
    for name, (_, _, short) in PASSES.items():
        for clock in ("cpu", "wall"):
            for side in ("with", "without"):
                key = f"{name}_{clock}_{side}"
                row(f"{short}, {side} T, {clock}", this[key], get(key))
            w, wo = f"{name}_{clock}_with", f"{name}_{clock}_without"
            old = None if ref is None else ref[w] / ref[wo]
            row(f"{short}, with/without, {clock}", this[w] / this[wo], old, "x")
    return table


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--reference", default=os.environ.get("IMUKIT_REFERENCE"), help="a tree DIR")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    args = p.parse_args()
    if args.worker:
        print(json.dumps(figures()))
        return
    trees = {"this": HERE.parent}
    if args.reference:
        trees["reference"] = Path(args.reference).resolve()
    runs: dict[str, list[dict[str, float]]] = {name: [] for name in trees}
    load = [os.getloadavg()[0]]
    for r in range(args.rounds):
        order = list(trees) if r % 2 == 0 else list(trees)[::-1]
        for name in order:
            runs[name].append(_tree_figures(trees[name]))
        load.append(os.getloadavg()[0])

    def median(name: str) -> dict[str, float]:
        return {k: float(np.median([f[k] for f in runs[name]])) for k in runs[name][0]}

    this = median("this")
    ref = median("reference") if "reference" in trees else None
    head = ("figure", "this tree", "reference" if ref is None else str(trees["reference"]), "ratio")
    table = [head, *_table(this, ref)]
    widths = [max(len(r[i]) for r in table) for i in range(4)]
    for i, r in enumerate(table):
        print(" | ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)))
        if i == 0:
            print("-|-".join("-" * w for w in widths))
    print(
        f"medians of {args.rounds} rounds (best of 7 calls each, of 5 and 3 for the fit); "
        f"1-min load average {' '.join(f'{v:.2f}' for v in load)}"
    )


if __name__ == "__main__":
    main()
