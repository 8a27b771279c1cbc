"""Benchmark rows of the strapdown error budget (imukit.budget):
the linear covariance analysis against the Monte Carlo of the same model, the
check it is tested with, in the same run."""

from __future__ import annotations

import numpy as np

from imukit import sim
from imukit.budget import monte_carlo_budget, strapdown_budget
from imukit.calibrate import least_squares
from timing import best_of


def rows() -> list[dict[str, object]]:
    truth = sim.ImuTruth.mems(seed=1)
    tumble = sim.tumble(truth, 24, seed=1)
    table = sim.rate_table(truth, seed=2)
    acc = least_squares(tumble.specific_force, tumble.accel_mean)
    gyr = least_squares(table.angular_rate, table.gyro_mean, kind="gyroscope")
    out: list[dict[str, object]] = []
    scenarios = (("static", (0.0, 0.0, 0.0)), ("rate (10, -5, 30) deg/s", (10.0, -5.0, 30.0)))
    for label, rate in scenarios:
        lin = best_of(lambda r=rate: strapdown_budget(acc, gyr, duration=60.0, rate_dps=r), 3)
        mc = best_of(
            lambda r=rate: monte_carlo_budget(
                acc, gyr, duration=60.0, rate_dps=r, rng=np.random.default_rng(0)
            ),
            3,
        )
        out.append(
            {
                "figure": f"strapdown_budget 60 s, {label}, vs monte_carlo_budget (2000 runs)",
                "imukit": lin,
                "reference": mc,
                "ratio": mc / lin,
                "unit": "s (ratio = Monte Carlo / linear)",
                "target": "(information: the budget is interactive)",
            }
        )
    return out
