"""``imukit simulate thermal``: a static IMU through a temperature profile.

``imukit simulate thermal -o soak.csv [--profile chamber|warm-up|soak]
[--low -20 --high 60] [--unevenness 0.5] [--tau 120] [--cycles 1] [--gradient
[--tau-slow 900]]`` writes the CSV ``t,ax,ay,az,gx,gy,gz,temp_c`` (SI, deg C, under a
``# units:`` line)
and a truth JSON with the bias and scale-factor polynomials of both kinds
(:mod:`imukit.sim.thermal`); with ``--gradient`` the thermal-gradient hysteresis
of :func:`imukit.sim.thermal.gradient_truth` (die lag ``--tau``, default 60 s,
and a slower package state ``--tau-slow``), its terms in the truth JSON.
With ``--thermometer-scale A,B`` a column ``thermometer_counts`` follows: the same
temperature read by a thermometer in whole counts (``degC = A * counts + B``), with
``temp_c`` beside it as its logged reference.
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import numpy as np
import typer

from imukit.cli.groups import simulate_app
from imukit.cli.options import finite, memory_fits, numbers, positive
from imukit.cli.outputs import check_outputs
from imukit.cli.recording_options import SampleRateOption
from imukit.cli.root import fail


class Profile(StrEnum):
    """Temperature profile."""

    chamber = "chamber"
    warm_up = "warm-up"
    soak = "soak"


@simulate_app.command("thermal")
def thermal_sim(
    output: Annotated[
        Path,
        typer.Option(
            "-o",
            "--output",
            help="CSV to write: '# units:' line, header t,ax,ay,az,gx,gy,gz,temp_c (s, "
            "m/s^2, rad/s, degC; thermometer_counts after it with --thermometer-scale), "
            "one row per sample.",
            dir_okay=False,
        ),
    ],
    truth: Annotated[
        Path | None, typer.Option("--truth", help="Truth JSON (default: OUTPUT.truth.json).")
    ] = None,
    profile: Annotated[Profile, typer.Option("--profile", help="Temperature profile.")] = (
        Profile.chamber
    ),
    duration: Annotated[float, typer.Option("--duration", help="Duration [s].")] = 1800.0,
    rate: SampleRateOption = None,
    low: Annotated[float, typer.Option("--low", help="Lowest temperature [degC].")] = -20.0,
    high: Annotated[float, typer.Option("--high", help="Highest temperature [degC].")] = 60.0,
    unevenness: Annotated[
        float, typer.Option("--unevenness", help="Chamber: bend of the ramp, 0 (even) to <1.")
    ] = 0.5,
    tau: Annotated[
        float | None, typer.Option("--tau", help="Thermal lag of the die [s] (default none).")
    ] = None,
    cycles: Annotated[
        int, typer.Option("--cycles", min=1, help="Chamber: heat-and-cool cycles (>= 1).")
    ] = 1,
    gradient: Annotated[
        bool,
        typer.Option(
            "--gradient",
            help="Thermal-gradient hysteresis: the die lags the thermometer (--tau, default "
            "60 s) and the bias follows the gradient to a slower package state (--tau-slow).",
        ),
    ] = False,
    tau_slow: Annotated[
        float,
        typer.Option("--tau-slow", help="With --gradient: the slow state's time constant [s]."),
    ] = 900.0,
    reference: Annotated[
        float, typer.Option("--reference", help="T_0 of the truth [degC].")
    ] = 25.0,
    seed: Annotated[int, typer.Option("--seed", min=0, help="Random seed (>= 0).")] = 0,
    thermometer_scale: Annotated[
        str | None,
        typer.Option(
            "--thermometer-scale",
            help="A,B: also write thermometer_counts, the temperature in whole counts of a "
            "thermometer with degC = A * counts + B (temp_c stays as its reference).",
        ),
    ] = None,
) -> None:
    """Static IMU (z up) through a temperature profile, with its truth polynomials.

    At 10 Hz unless --rate says otherwise.
    """
    from imukit.io.atomic import atomic_text
    from imukit.sim import thermal as st

    truth_path = truth if truth is not None else output.with_suffix(".truth.json")
    check_outputs({"-o": output, "--truth": truth_path})
    positive("--duration", duration, "s")
    rate_hz = float(rate if rate is not None else 10.0)
    positive("--tau", tau, "s")
    positive("--tau-slow", tau_slow, "s")
    if gradient and tau is None:
        tau = 60.0
    for flag, value in (("--low", low), ("--high", high), ("--reference", reference)):
        finite(flag, value, "degC")
    if not low < high:
        fail(f"--low must be below --high; got {low:g} and {high:g} degC")
    if not 0.0 <= unevenness < 1.0:
        fail(f"--unevenness must be in [0, 1); got {unevenness:g}")
    scale = None if thermometer_scale is None else numbers("--thermometer-scale", thermometer_scale)
    if scale is not None and (len(scale) != 2 or scale[0] == 0.0):
        fail(
            "--thermometer-scale takes A,B (degC = A * counts + B, A != 0); "
            f"got {thermometer_scale!r}"
        )
    # t, temperature, 3 accel and 3 gyro columns, with the simulator's copies.
    memory_fits("--duration", duration * rate_hz * 8.0 * 8 * 4, "the recording")
    if profile is Profile.chamber:
        prof = st.chamber_cycle(
            duration, rate_hz, low=low, high=high, unevenness=unevenness, cycles=cycles
        )
    elif profile is Profile.warm_up:
        prof = st.warm_up(duration, rate_hz, start=low, end=high, tau=duration / 4)
    else:
        levels = tuple(np.linspace(low, high, 5))
        step = duration / 5
        prof = st.soak_steps(levels, dwell=0.6 * step, transition=0.4 * step, rate=rate_hz)
    if gradient:
        acc_truth = st.gradient_truth(
            "accelerometer", reference=reference, seed=seed, tau=tau, tau_slow=tau_slow
        )
        gyr_truth = st.gradient_truth(
            "gyroscope", reference=reference, seed=seed + 7, tau=tau, tau_slow=tau_slow
        )
    else:
        acc_truth = st.mems_truth("accelerometer", reference=reference, seed=seed, tau=tau)
        gyr_truth = st.mems_truth("gyroscope", reference=reference, seed=seed + 7, tau=tau)
    acc = st.static_soak(
        prof,
        acc_truth,
        [0.0, 0.0, 9.80665],
        sigma=2e-3,
        seed=seed + 1,
    )
    gyr = st.static_soak(
        prof,
        gyr_truth,
        [0.0, 0.0, 0.0],
        sigma=2e-4,
        seed=seed + 2,
    )
    if truth_path.resolve() == output.resolve():
        fail("--truth must differ from --output")
    columns = [prof.t, acc.z_out, gyr.z_out, prof.temperature]
    if scale is not None:
        columns.append(np.round((prof.temperature - scale[1]) / scale[0]))
    rows = np.column_stack(columns)
    try:
        with atomic_text(output) as fh:
            # the units line, as every simulated CSV has: integer time stamps at 1 Hz
            # would otherwise be judged milliseconds
            fh.write(
                "# units: t=s, accel=m/s^2, gyro=rad/s, temp_c=degC"
                + (", thermometer_counts=counts\n" if scale else "\n")
            )
            fh.write("t,ax,ay,az,gx,gy,gz,temp_c" + (",thermometer_counts\n" if scale else "\n"))
            np.savetxt(fh, rows, delimiter=",", fmt="%.17g")
        with atomic_text(truth_path) as fh:
            payload = {
                "profile": prof.name,
                "accelerometer": acc.truth_dict(),
                "gyroscope": gyr.truth_dict(),
            }
            fh.write(json.dumps(payload, indent=2) + "\n")
    except OSError as exc:
        fail(f"cannot write {output} / {truth_path}: {exc.strerror or exc}")
    typer.echo(
        f"wrote {output} ({prof.t.size} samples, {prof.name}, {low:g}..{high:g} deg C"
        + (f", lag tau {tau:g} s" if tau else "")
        + (f", gradient hysteresis tau_slow {tau_slow:g} s" if gradient else "")
        + f") and {truth_path}"
    )
