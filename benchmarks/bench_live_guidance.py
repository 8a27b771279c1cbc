"""Benchmark rows of issue 21 (guidance): is "done" honest, are bad sessions named?

Simulated hand-held sessions (:func:`imukit.sim.handheld`, one consumer-MEMS IMU,
:meth:`imukit.sim.ImuTruth.mems` seed 0, a new session seed each) fed to
:class:`imukit.live.guidance.Guide` at full speed in 0.1 s chunks, refits inline
(``background=False``, the states then depend on the samples only):

- honesty: stop at the first "done"; per parameter, the RMS std shown then over
  the spread (std, ddof 1) of the estimates across sessions (target 0.8-1.25; with
  S sessions the spread itself is known to ~1/sqrt(2(S-1)), 16 % at 20);
- stopping at "done" meets every target: the field calibration of what was
  recorded up to the stop (the result ``imukit record --calibrate`` keeps) has
  every std within its target (target >= 95 %);
- degenerate sessions (:mod:`imukit.sim.degenerate`, each kind) named by their
  warning before the session ends (target 100 %), good sessions (30 poses, to the
  end) given any degenerate warning (target <= 2 %).

Counts are options (small by default)::

    python benchmarks/bench_live_guidance.py --sessions 20 --degenerate 50 --good 100

or ``IMUKIT_BENCH_LIVE=20,50,100 python benchmarks/run.py live_guidance``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import re
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

from imukit import sim
from imukit.calibrate.field import FieldCalibrationError, calibrate_field
from imukit.live.guidance import Guide
from imukit.live.guidance.fitting import _field_vectors
from imukit.live.guidance.targets import plan_layout
from imukit.live.scripts import script_session
from imukit.sim.degenerate import DEGENERATE_KINDS, degenerate

CHUNK = 10
DEGENERATE_CODES = {
    "single-axis",
    "one-plane",
    "few-faces",
    "no-rest",
    "moved-in-rest",
    "gyro-saturated",
    "accel-saturated",
}


LATITUDE = 45.0  # the simulator's site (imukit.earth.DEFAULT_LATITUDE)


def white_only(truth: sim.ImuTruth) -> sim.ImuTruth:
    """The same IMU with white noise only: a constant bias, the model the field fit assumes."""
    out = truth
    for kind in ("accelerometer", "gyroscope"):
        s = getattr(out, kind)
        noise = sim.NoiseModel(white_noise_density=s.noise.white_noise_density)
        out = dataclasses.replace(out, **{kind: dataclasses.replace(s, noise=noise)})
    return out


def drift_run(truth: sim.ImuTruth, seed: int) -> tuple[sim.HandheldResult, Any]:
    """A 40-pose session of ``truth`` with its bias drift kept apart (as
    :func:`imukit.sim.parts.drift_session` does), and ``moving(n)``: the truth of each
    field-plan parameter that moves with the drift when the first ``n`` samples are
    fitted, (30,) the mean bias over them at the biases' places (docs/model.md
    section 4: the field fit's ``b`` is the recording's mean bias), NaN elsewhere
    (those are constants of the IMU)."""
    quiet = sim.ImuTruth(
        dataclasses.replace(truth.accelerometer, noise=sim.NoiseModel()),
        dataclasses.replace(truth.gyroscope, noise=sim.NoiseModel()),
    )
    geometry = sim.handheld(quiet, 40, seed=seed)
    rng = np.random.default_rng(np.random.SeedSequence(seed).spawn(3)[2])
    out, drifts = {}, {}
    for kind, z in (("accelerometer", geometry.true_accel), ("gyroscope", geometry.true_gyro)):
        s = getattr(truth, kind)
        white, drift = s.noise.sample_parts(geometry.rate_hz, geometry.t.size, 3, rng)
        out[kind] = s.output(
            z, rate_hz=geometry.rate_hz, specific_force=geometry.true_accel, noise=white + drift
        )
        drifts[kind] = (s.model.cluster.b, drift * np.linalg.norm(s.model.cluster.M, axis=1))
    run = dataclasses.replace(
        geometry, truth=truth, accel=out["accelerometer"], gyro=out["gyroscope"]
    )
    names = [n for n, _, _ in plan_layout("field")]

    def moving(n: int) -> np.ndarray:
        out = np.full(len(names), np.nan)
        for sensor, kind in (("accel", "accelerometer"), ("gyro", "gyroscope")):
            b, d = drifts[kind]
            mean = b + d[:n].mean(axis=0)
            for k, axis in enumerate("xyz"):
                out[names.index(f"{sensor}.b_{axis}")] = mean[k]
        return out

    return run, moving


def _feed_until_done(run: sim.HandheldResult, noise: Any = None) -> tuple[Guide, int] | None:
    guide = Guide("field", background=False, latitude=LATITUDE, noise=noise)
    for i in range(0, run.t.size, CHUNK):
        j = i + CHUNK
        guide.feed(run.t[i:j], run.accel[i:j], run.gyro[i:j])
        if guide.state().done:
            return guide, min(j, run.t.size)
    return None


DRIFT_PART = "BMI160"
"""The consumer part of the drift sessions (:data:`imukit.sim.parts.PARTS`)."""


def kept_drift(run: sim.HandheldResult) -> Any:
    """``moving(n)`` of :func:`drift_run` from the drift the simulation kept
    (``run.accel_drift``, ``run.gyro_drift``): the mean true bias over the first ``n``
    samples at the biases' places, NaN elsewhere."""
    names = [n for n, _, _ in plan_layout("field")]

    def moving(n: int) -> np.ndarray:
        out = np.full(len(names), np.nan)
        for sensor, s, d in (
            ("accel", run.truth.accelerometer, run.accel_drift),
            ("gyro", run.truth.gyroscope, run.gyro_drift),
        ):
            mean = s.model.cluster.b + (0.0 if d is None else d[:n].mean(axis=0))
            for k, axis in enumerate("xyz"):
                out[names.index(f"{sensor}.b_{axis}")] = mean[k]
        return out

    return moving


def honesty(
    sessions: int,
    drift: bool = False,
    noise_file: bool = False,
    device: bool = False,
    first_seed: int = 1000,
) -> dict[str, Any]:
    """Shown std at "done" against the spread of the estimates, and targets met on stopping.

    ``drift``: one :data:`DRIFT_PART` IMU (seed 0), its bias drift kept (the biases
    judged against each recording's mean bias); ``noise_file``: the guide given the
    part's noise file (its terms, as ``imukit record --noise``); ``device``: the
    sessions ``imukit simulate device --imu-seed 0`` streams (the MEMS preset with its
    drift, :func:`through_pty`'s samples, in-process), the biases judged against each
    session's mean bias. Session seeds from ``first_seed``.
    """
    from imukit.sim.parts import PARTS

    noise = None
    if drift:
        truth = PARTS[DRIFT_PART].truth(0, gyro_g_sensitivity=1e-4)
        noise = PARTS[DRIFT_PART].noise_file() if noise_file else None
    elif device:
        truth = sim.ImuTruth.mems(0)
    else:
        truth = white_only(sim.ImuTruth.mems(seed=0))
    est, shown, met, times, undone = [], [], 0, [], 0
    for k in range(first_seed, first_seed + sessions):
        if drift:  # the biases judged against the recording's mean bias
            run, moving = drift_run(truth, k)
        elif device:
            run = script_session("good", truth, duration_s=GOOD_S, seed=k)
            moving = kept_drift(run)
        else:
            run, moving = sim.handheld(truth, 40, seed=k), lambda n: np.full(30, np.nan)
        out = _feed_until_done(run, noise)
        if out is None:
            undone += 1
            continue
        guide, n = out
        fit = guide.fit
        assert fit is not None
        truth_n = moving(n)
        est.append(np.where(np.isnan(truth_n), fit.values, fit.values - truth_n))
        shown.append(fit.stds)
        times.append(run.t[n - 1])
        try:
            res = calibrate_field(
                run.t[:n],
                run.accel[:n],
                run.gyro[:n],
                gyro_unit="rad/s",
                latitude=LATITUDE,
                noise=noise,
            )
            _, s = _field_vectors(res.accelerometer_fit, res.gyroscope_fit)
            met += bool(np.all(s <= np.array([p.target for p in guide.parameters])))
        except FieldCalibrationError:
            pass
    e, s = np.array(est), np.array(shown)
    ratio = np.sqrt(np.mean(s**2, axis=0)) / np.std(e, axis=0, ddof=1)
    return {
        "ratio": ratio,
        "shown2": np.mean(s**2, axis=0),
        "spread2": np.var(e, axis=0, ddof=1),
        "met": met,
        "done": len(est),
        "undone": undone,
        "median_done_s": float(np.median(times)) if times else float("nan"),
    }


def _flags(run: sim.HandheldResult) -> set[str]:
    guide = Guide("field", background=False, latitude=LATITUDE)
    seen: set[str] = set()
    last = run.t.size - 1
    for i in range(0, run.t.size, CHUNK):
        j = min(i + CHUNK, last)  # every state before the last sample
        if j <= i:
            break
        guide.feed(run.t[i:j], run.accel[i:j], run.gyro[i:j])
        seen |= set(guide.state().warning_codes)
    return seen


def flagging(per_kind: int, good: int) -> dict[str, Any]:
    """Share of degenerate sessions named by their own warning; good sessions warned."""
    named = {}
    for kind in DEGENERATE_KINDS:
        hits = 0
        for k in range(per_kind):
            run = degenerate(kind, sim.ImuTruth.mems(seed=k), seed=2000 + k)
            hits += kind in _flags(run)
        named[kind] = hits
    wrong, codes = 0, {}
    for k in range(good):
        run = sim.handheld(sim.ImuTruth.mems(seed=k), 30, seed=3000 + k)
        bad = _flags(run) & DEGENERATE_CODES
        wrong += bool(bad)
        for c in bad:
            codes[c] = codes.get(c, 0) + 1
    return {"named": named, "wrong": wrong, "wrong_codes": codes}


# through the pty: the device and the recorder as the user runs them ------------------

PTY_SPEED = 10.0
SAVE: Path | None = None
"""``--save``: where :func:`honesty_pty` writes each session's figures (npz)."""
GOOD_S = 210.0  # 40 poses after the 10 s initial rest (as the in-process honesty sessions)
BAD_S = 100.0  # 18 poses of each bad kind


def _cli(*args: str, **kw: Any) -> subprocess.Popen[str]:
    root = Path(__file__).resolve().parents[1] / "python"
    env = {**os.environ, "PYTHONPATH": str(root), "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.Popen(
        [sys.executable, "-c", "from imukit.cli import main; main()", *args],
        env=env,
        text=True,
        **kw,
    )


def _poll_page(rec: subprocess.Popen[str], seen: dict[str, Any]) -> None:
    """Read the recorder's stderr; once it prints its page, poll ``/state.json`` every
    0.2 s until it exits, keeping the warning codes of each state with the samples it
    had seen (``seen["states"]``: (samples, codes)) and the stderr lines."""
    import json
    import urllib.request

    assert rec.stderr is not None
    url: list[str] = []

    def poll() -> None:
        while rec.poll() is None:
            try:
                with urllib.request.urlopen(url[0] + "state.json", timeout=2) as r:
                    body = json.loads(r.read())
            except OSError:
                time.sleep(0.2)
                continue
            st = body.get("state")
            if st is not None:
                codes = {w["code"] for w in st.get("warnings", [])}
                seen["states"].append((int(st["samples"]), codes))
            time.sleep(0.2)

    poller = None
    for line in rec.stderr:
        seen["stderr"].append(line)
        m = re.search(r"live page: (http://\S+)", line)
        if m and poller is None:
            url.append(m.group(1).rstrip("/") + "/")
            poller = threading.Thread(target=poll, daemon=True)
            poller.start()
    if poller is not None:
        poller.join(5)


def through_pty(script: str, seed: int, duration_s: float, until_done: bool) -> dict[str, Any]:
    """One session: ``imukit simulate device --serial --speed 10`` into ``imukit record
    serial:PATH [--until done] --view none --web``; the recording read back and fitted.

    Returns the exit code, the warnings shown before the end (the page's states, polled
    every 0.2 s as a browser polls them, while the recorder had seen fewer samples than
    the device sends), the recording's field fit (values, std: what the recorder's last
    state shows, :func:`~imukit.live.guidance.fitting.fit_field` of the same samples),
    the samples kept and ``moving``: :func:`drift_run`'s ``moving(n)`` for the samples
    the recorder kept (the mean true bias over them, from the device's ``--truth``).
    """
    from imukit.io import read
    from imukit.live.guidance.fitting import fit_field

    work = Path(tempfile.mkdtemp(prefix="bench-guide-"))
    truth_path = work / "truth.json"
    dev = _cli(
        "simulate", "device", "--serial", "--script", script, "--seed", str(seed),
        "--imu-seed", "0", "--speed", f"{PTY_SPEED:g}", "--duration", f"{duration_s:g}",
        "--truth", str(truth_path), stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    assert dev.stdout is not None
    path = dev.stdout.readline().strip()
    out = work / "s.csv"
    args = ["record", f"serial:{path}", "-o", str(out), "--view", "none", "--web"]
    args += ["--web-port", "0", "--latitude", f"{LATITUDE:g}"]
    args += ["--until", "done"] if until_done else []
    rec = _cli(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    seen: dict[str, Any] = {"states": [], "stderr": []}
    reader = threading.Thread(target=_poll_page, args=(rec, seen), daemon=True)
    reader.start()
    assert rec.stdout is not None
    stdout = rec.stdout.read()
    rec.wait(timeout=duration_s / PTY_SPEED * 4 + 120)
    reader.join(10)
    stderr = "".join(seen["stderr"])
    dev.kill()
    dev.wait(10)
    sent = script_session(script, sim.ImuTruth.mems(0), duration_s=duration_s, seed=seed).t.size
    warned: set[str] = set()
    for samples, codes in seen["states"]:
        if samples < sent:  # shown while the device was still streaming
            warned |= codes
    if not out.is_file():  # the recorder refused or failed: say so, count it as not done
        shutil.rmtree(work, ignore_errors=True)
        return {"code": rec.returncode, "warned": warned, "values": None, "stds": None,
                "source": "none", "samples": 0, "t_end": float("nan"),
                "stdout": stdout + stderr}  # fmt: skip
    got = read(out)
    fit = fit_field(got.t, got.accel, got.gyro, latitude=LATITUDE)
    moving = mean_true_bias(truth_path, got.t)
    shutil.rmtree(work, ignore_errors=True)  # a truth of a few MB each session
    return {
        "code": rec.returncode,
        "warned": warned,
        "values": fit.values,
        "stds": fit.stds,
        "source": fit.source,
        "samples": int(got.t.shape[0]),
        "t_end": float(got.t[-1]),
        "moving": moving,
        "stdout": stdout,
    }


def mean_true_bias(truth_path: Path, t: np.ndarray) -> np.ndarray:
    """(30,) the mean true bias over the samples at times ``t`` (s) at the field plan's
    bias places, NaN elsewhere (as :func:`drift_run`'s ``moving``), from the truth
    ``imukit simulate device --truth`` wrote (``bias_by_sample``: one row per sample
    sent, the sample k at ``t = k / rate_hz``); ``t`` the time stamps of the samples
    the recorder kept, matched exactly (the text is shortest round-trip).
    """
    import json

    doc = json.loads(truth_path.read_text())
    sent = np.arange(int(doc["n_samples"])) / float(doc["rate_hz"])
    idx = np.searchsorted(sent, t)
    if idx.size == 0 or idx[-1] >= sent.size or not np.array_equal(sent[idx], t):
        raise RuntimeError(f"{truth_path}: the recording's time stamps are not samples sent")
    names = [n for n, _, _ in plan_layout("field")]
    out = np.full(len(names), np.nan)
    for sensor in ("accel", "gyro"):
        mean = np.asarray(doc["bias_by_sample"][sensor])[idx].mean(axis=0)
        for k, axis in enumerate("xyz"):
            out[names.index(f"{sensor}.b_{axis}")] = mean[k]
    return out


def honesty_pty(sessions: int, first_seed: int = 1000) -> dict[str, Any]:
    """:func:`honesty` through the pty: one IMU (MEMS preset, seed 0, its bias drift
    included), a new session seed each, stopped by ``--until done``.

    Two yardsticks: ``ratio``, the std shown over the spread of the final estimates
    across sessions (the mean bias of each session wanders with the drift, and that
    wander is in this spread), and ``ratio_mean_bias``, over the spread of each
    session's errors, the biases against the session's mean true bias over the
    samples the recorder fitted (what the field fit's ``b`` estimates, docs/model.md
    section 4; :func:`honesty` with ``drift``). The two differ at the biases only.
    """
    parameters = Guide("field").parameters
    targets = np.array([p.target for p in parameters])
    est, err, shown, met, times, undone, wrong = [], [], [], 0, [], 0, 0
    for k in range(sessions):
        r = through_pty("good", first_seed + k, GOOD_S, until_done=True)
        wrong += bool(r["warned"] & DEGENERATE_CODES)
        if r["code"] != 0 or r["source"] != "fit":
            undone += 1
            print(f"# session {k}: exit {r['code']}: {r['stdout'][-300:]}", file=sys.stderr)
            continue
        est.append(r["values"])
        err.append(np.where(np.isnan(r["moving"]), r["values"], r["values"] - r["moving"]))
        shown.append(r["stds"])
        times.append(r["t_end"])
        met += bool(np.all(r["stds"] <= targets))
    e, d, s = np.array(est), np.array(err), np.array(shown)
    if SAVE is not None:  # each session's figures, to look at again without running
        np.savez(SAVE, estimates=e, errors=d, stds=s, done_s=np.array(times))
    ratio = np.sqrt(np.mean(s**2, axis=0)) / np.std(e, axis=0, ddof=1)
    return {
        "ratio": ratio,
        "shown2": np.mean(s**2, axis=0),
        "spread2": np.var(e, axis=0, ddof=1),
        "ratio_mean_bias": np.sqrt(np.mean(s**2, axis=0)) / np.std(d, axis=0, ddof=1),
        "spread2_mean_bias": np.var(d, axis=0, ddof=1),
        "met": met,
        "done": len(est),
        "undone": undone,
        "median_done_s": float(np.median(times)) if times else float("nan"),
        "wrong": wrong,
    }


BAD_SEED = 2000
"""Seed of the first session of each bad kind (``--bad-first-seed``)."""


def flagging_pty(per_kind: int, good: int) -> dict[str, Any]:
    """:func:`flagging` through the pty (each kind's script, seeds :data:`BAD_SEED` + k)."""
    named = {}
    for kind in DEGENERATE_KINDS:
        named[kind] = sum(
            kind in through_pty(kind, BAD_SEED + k, BAD_S, until_done=False)["warned"]
            for k in range(per_kind)
        )
    wrong, codes = 0, {}
    for k in range(good):
        bad = through_pty("good", 3000 + k, GOOD_S, until_done=False)["warned"] & DEGENERATE_CODES
        wrong += bool(bad)
        for c in bad:
            codes[c] = codes.get(c, 0) + 1
    return {"named": named, "wrong": wrong, "wrong_codes": codes}


def _counts() -> tuple[int, int, int]:
    env = os.environ.get("IMUKIT_BENCH_LIVE")
    if env:
        a, b, c = (int(x) for x in env.split(","))
        return a, b, c
    return 6, 4, 10


def rows(
    sessions: int | None = None,
    per_kind: int | None = None,
    good: int | None = None,
    drift: bool = False,
    pty: bool = False,
    noise_file: bool = False,
    device: bool = False,
    first_seed: int = 1000,
) -> list[dict[str, Any]]:
    """The table's rows (``pty``: every session through the pty, :func:`through_pty`)."""
    ds, dk, dg = _counts()
    sessions = ds if sessions is None else sessions
    per_kind = dk if per_kind is None else per_kind
    good = dg if good is None else good
    out: list[dict[str, Any]] = []
    if sessions:
        h = (
            honesty_pty(sessions, first_seed)
            if pty
            else honesty(sessions, drift, noise_file, device, first_seed)
        )
        names = [n for n, _, _ in plan_layout("field")]
        groups = [g for _, g, _ in plan_layout("field")]
        # through the pty the biases have two yardsticks (honesty_pty): both shown
        yardsticks = [("ratio", "spread2", "spread across sessions")]
        if "ratio_mean_bias" in h:
            yardsticks.append(("ratio_mean_bias", "spread2_mean_bias", "session's mean bias"))
        for group in dict.fromkeys(groups):
            idx = [i for i, g in enumerate(groups) if g == group]
            for key, spread, what in yardsticks:
                if key != "ratio" and not group.endswith(".bias"):
                    continue  # the same figure: only the biases move with the drift
                label = f" against the {what}" if len(yardsticks) > 1 else ""
                r = h[key][idx]
                worst = names[idx[int(np.argmax(np.abs(np.log(r))))]]
                # pooled over the group's P parameters: the spread known to ~1/sqrt(2 (S-1) P)
                pooled = float(np.sqrt(np.sum(h["shown2"][idx]) / np.sum(h[spread][idx])))
                out.append(
                    {
                        "figure": f"std shown at done / spread, {group}{label} (min..max; "
                        f"worst {worst}), {h['done']} sessions",
                        "imukit": f"{r.min():.2f}..{r.max():.2f} (pooled {pooled:.2f})",
                        "reference": "",
                        "ratio": "",
                        "unit": "",
                        "target": "0.8-1.25",
                    }
                )
        final = h.get("ratio_mean_bias", h["ratio"])
        inside = np.mean((final >= 0.8) & (final <= 1.25))
        out.append(
            {
                "figure": f"parameters with ratio in 0.8-1.25 (of {len(names)}"
                + ("; biases against the session's mean bias)" if "ratio_mean_bias" in h else ")"),
                "imukit": f"{inside:.0%}",
                "unit": "",
                "target": "100 %",
            }
        )
        out.append(
            {
                "figure": f"stopping at done meets every target ({h['done']} done, "
                f"{h['undone']} never done; median done at {h['median_done_s']:.0f} s)",
                "imukit": f"{h['met'] / max(sessions, 1):.0%}",
                "unit": "",
                "target": ">= 95 %",
            }
        )
        if "wrong" in h:
            out.append(
                {
                    "figure": f"good sessions (stopped at done) warned wrongly ({sessions})",
                    "imukit": f"{h['wrong'] / max(sessions, 1):.1%}",
                    "unit": "",
                    "target": "<= 2 %",
                }
            )
    if per_kind == 0 and good == 0:  # honesty only
        return out
    f = flagging_pty(per_kind, good) if pty else flagging(per_kind, good)
    for kind, hits in f["named"].items():
        out.append(
            {
                "figure": f"{kind} sessions named before the end ({per_kind})",
                "imukit": f"{hits / max(per_kind, 1):.0%}",
                "unit": "",
                "target": "100 %",
            }
        )
    out.append(
        {
            "figure": f"good sessions warned wrongly ({good}) {f['wrong_codes'] or ''}",
            "imukit": f"{f['wrong'] / max(good, 1):.1%}",
            "unit": "",
            "target": "<= 2 %",
        }
    )
    return out


def main(argv: list[str]) -> int:
    """Print the rows as a table."""
    global SAVE, BAD_SEED
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sessions", type=int, default=None, help="honesty sessions (default 6)")
    p.add_argument("--degenerate", type=int, default=None, help="sessions per bad kind (default 4)")
    p.add_argument("--good", type=int, default=None, help="good sessions for false warnings (10)")
    p.add_argument(
        "--drift",
        action="store_true",
        help="honesty sessions with the bias drift of the MEMS truth (the biases judged "
        "against each recording's mean bias, the field fit's b)",
    )
    p.add_argument(
        "--through-pty",
        action="store_true",
        help="every session streamed by imukit simulate device --serial --speed 10 into "
        "imukit record serial:PATH --until done (one IMU, its bias drift included)",
    )
    p.add_argument(
        "--noise-file",
        action="store_true",
        help="--drift: the guide given the part's noise file (imukit record --noise)",
    )
    p.add_argument(
        "--device",
        action="store_true",
        help="honesty sessions in-process on the samples --through-pty streams (the MEMS "
        "preset with its drift; the biases judged against each session's mean bias)",
    )
    p.add_argument("--first-seed", type=int, default=1000, help="seed of the first session")
    p.add_argument(
        "--bad-first-seed", type=int, default=BAD_SEED, help="--through-pty: first bad seed"
    )
    p.add_argument("--save", type=Path, default=None, help="--through-pty: sessions' figures (npz)")
    a = p.parse_args(argv)
    SAVE, BAD_SEED = a.save, a.bad_first_seed
    start = time.perf_counter()
    table = rows(
        a.sessions, a.degenerate, a.good, a.drift, a.through_pty, a.noise_file, a.device,
        a.first_seed,
    )  # fmt: skip
    width = max(len(r["figure"]) for r in table)
    print(f"{'figure'.ljust(width)} | imukit                   | target")
    print("-" * (width + 28))
    for r in table:
        print(f"{r['figure'].ljust(width)} | {str(r['imukit']).ljust(24)} | {r['target']}")
    print(f"# {time.perf_counter() - start:.0f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
