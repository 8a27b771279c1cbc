"""Former name of :mod:`imukit.budget` (the navigation error budget).

Importing it still works and warns: the budget has one name in every layer
(``imukit.budget``, the core's ``budget`` module, the ``imukit budget`` command).
"""

from __future__ import annotations

import warnings

from imukit.budget import (
    NAV_AXES,
    Budget,
    budget_table,
    compensation_jacobian,
    input_covariance,
    monte_carlo_budget,
    plot_budget,
    strapdown_budget,
)

warnings.warn(
    "imukit.performance is deprecated; import imukit.budget (same functions)",
    DeprecationWarning,
    stacklevel=2,
)

__all__ = [
    "NAV_AXES",
    "Budget",
    "budget_table",
    "compensation_jacobian",
    "input_covariance",
    "monte_carlo_budget",
    "plot_budget",
    "strapdown_budget",
]
