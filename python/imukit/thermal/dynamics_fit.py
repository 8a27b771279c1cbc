"""Fit of a temperature model with dynamic terms (:mod:`imukit.thermal.dynamics`):
the polynomial of the die temperature and the gradient, rate and branch terms,
from a static run in one pose.

Given the time constants the model is linear in its coefficients: weighted least
squares with equal total weight per temperature band (as :func:`imukit.thermal.fit.thermal`),
covariance by the sandwich ``A^-1 B A^-1`` per axis. The time constants are found
by a search on the weighted residual: the die lag ``tau`` by a log grid and golden
section (the polynomial's own search), then the slow state's ``tau_slow`` the same
way with ``tau`` held. The rate is smoothed over :data:`RATE_FRACTION` of the run
(at least :data:`RATE_SAMPLES` sample spacings); the branch switches at
:data:`THRESHOLD_FRACTION` of the median rate of the sweeps.

The states are those of the whole record (the thermometer is read throughout);
``use`` selects the samples whose outputs are fitted, so that cross-validation can
hold out a sweep's outputs without cutting the thermometer's history
(:mod:`imukit.thermal.selection`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.errors import BadInputError
from imukit.thermal.bands import DEFAULT_BANDS, bands
from imukit.thermal.dynamics import TERMS, Dynamics
from imukit.thermal.fit import (
    ThermalFit,
    _check,
    _groups,
    _require_span,
    _undetermined,
    band_means,
    residual_figures,
)
from imukit.thermal.hysteresis import direction, hysteresis
from imukit.thermal.model import KINDS, ThermalModel

RATE_FRACTION = 0.01
"""The rate's smoothing time constant as a fraction of the run's duration."""
RATE_SAMPLES = 5.0
"""... and at least this many median sample spacings."""
THRESHOLD_FRACTION = 0.2
"""The branch switches at this fraction of the median |rate| of the heating and
cooling samples."""
SLOW_GRID = (30.0, 0.5)
"""The slow state's search: from 30 s to half the run's duration."""


def _search(cost: Any, low: float, high: float, n: int = 12, steps: int = 14) -> float:
    """The minimiser of ``cost(tau)`` over a log grid from low to high, refined by
    golden section on the log in the bracket of the grid's best.
    """
    grid = np.linspace(math.log(low), math.log(high), n)
    costs = [cost(math.exp(g)) for g in grid]
    i = int(np.argmin(costs))
    lo, hi = grid[max(i - 1, 0)], grid[min(i + 1, grid.size - 1)]
    g = (math.sqrt(5) - 1) / 2
    c, d = hi - g * (hi - lo), lo + g * (hi - lo)
    fc, fd = cost(math.exp(c)), cost(math.exp(d))
    for _ in range(steps):
        if fc < fd:
            hi, d, fd = d, c, fc
            c = hi - g * (hi - lo)
            fc = cost(math.exp(c))
        else:
            lo, c, fc = c, d, fd
            d = lo + g * (hi - lo)
            fd = cost(math.exp(d))
    return math.exp((lo + hi) / 2)


class _Problem:
    """The data of one fit and the linear solve at given time constants."""

    def __init__(
        self,
        t: FloatArray,
        temp: FloatArray,
        z: FloatArray,
        use: npt.NDArray[np.bool_],
        order: int,
        terms: tuple[str, ...],
        n_bands: int,
        weighting: str,
    ) -> None:
        self.t, self.temp, self.z, self.use = t, temp, z, use
        self.order, self.terms = order, terms
        self.band = bands(temp[use], n_bands)
        self.groups = _groups(self.band, direction(t, temp)[use], weighting)
        self.w = self.groups.sample_weight
        steps = np.diff(t)
        h = float(np.median(steps[steps > 0])) if np.any(steps > 0) else 1.0
        self.span = max(float(t[-1] - t[0]), 10 * h)
        self.tau_rate = (
            max(RATE_FRACTION * self.span, RATE_SAMPLES * h)
            if ("rate" in terms or "branch" in terms)
            else None
        )
        self.threshold: float | None = None
        if "branch" in terms:
            assert self.tau_rate is not None
            probe = Dynamics(("rate",), np.zeros((1, 3)), tau_rate=self.tau_rate)
            r = probe.states(t, temp, None).states[:, 2]
            moving = direction(t, temp) != 0
            self.threshold = THRESHOLD_FRACTION * float(
                np.median(np.abs(r[moving])) if np.any(moving) else np.median(np.abs(r))
            )

    def dynamics(self, tau_slow: float | None, coef: FloatArray | None = None) -> Dynamics | None:
        if not self.terms:
            return None
        n = self.z.shape[1]
        return Dynamics(
            self.terms,
            np.zeros((len(self.terms), n)) if coef is None else coef,
            tau_slow=tau_slow,
            tau_rate=self.tau_rate,
            threshold=self.threshold,
        )

    def solve(self, tau: float | None, tau_slow: float | None, ref: float | None) -> dict[str, Any]:
        """Weighted least squares at the time constants: coefficients in T units."""
        dyn = self.dynamics(tau_slow)
        if dyn is not None:
            states = dyn.states(self.t, self.temp, tau).states
            die = states[:, 0]
            reg = dyn.regressors(states)[self.use]
        else:
            from imukit.thermal.model import die_temperature

            die = die_temperature(self.t, self.temp, tau) if tau else self.temp
            reg = np.zeros((int(self.use.sum()), 0))
        d = die[self.use]
        low, high = float(d.min()), float(d.max())
        r0 = 0.5 * (low + high) if ref is None else ref
        s = float(np.max(np.abs(d - r0))) or 1.0
        x = (d - r0) / s
        p1 = self.order + 1
        rs = np.sqrt(np.mean(reg**2, axis=0))
        rs[rs == 0] = 1.0
        design = np.column_stack([np.vander(x, p1, increasing=True), reg / rs])
        zu = self.z[self.use]
        # normal equations of the scaled columns (x in [-1, 1], the states at unit RMS)
        wd = design * self.w[:, None]
        try:
            coef = np.linalg.solve(wd.T @ design, wd.T @ zu)
        except np.linalg.LinAlgError:
            coef = np.linalg.lstsq(
                design * np.sqrt(self.w)[:, None], zu * np.sqrt(self.w)[:, None], rcond=None
            )[0]
        resid = zu - design @ coef
        unit = np.r_[s ** -np.arange(p1, dtype=float), 1.0 / rs]
        return {
            "coef": coef * unit[:, None],
            "resid": resid,
            "design": design,
            "unit": unit,
            "ref": r0,
            "low": low,
            "high": high,
            "dyn": dyn,
        }

    def cost(self, sol: dict[str, Any], norm: FloatArray) -> float:
        r = sol["resid"]
        return float(np.einsum("ki,k,ki,i->", r, self.w, r, norm))


def fit_dynamics(
    t: Any,
    temperature: Any,
    z_out: Any,
    *,
    kind: str,
    order: int = 3,
    lag: bool = False,
    terms: tuple[str, ...] = ("gradient",),
    use: Any = None,
    reference: float | None = None,
    base: Any = None,
    temperature_unit: str = "degC",
    n_bands: int = DEFAULT_BANDS,
    weighting: str = "bands",
) -> ThermalFit:
    """Fit the polynomial of the die temperature with the dynamic ``terms``.

    Parameters
    ----------
    t, temperature, z_out
        (K,) s, (K,) thermometer reading in ``temperature_unit``, (K, N) outputs at
        rest in one pose (SI of the kind, or the units of ``base``).
    kind, order, reference, base, temperature_unit, n_bands, weighting
        As :func:`imukit.thermal.fit.thermal`.
    lag
        Estimate the die lag ``tau`` (s).
    terms
        A subset of ``("gradient", "rate", "branch")`` (empty: the polynomial,
        with the lag when asked, fitted the same way).
    use
        (K,) bool, the samples whose outputs are fitted (default all); the
        thermometer's history is read over all K.

    Returns
    -------
    ThermalFit
        The model (with :attr:`ThermalModel.dynamics`), the covariance of its
        linear parameters given the time constants, the residual figures and the
        hysteresis check of the residuals. ``tau_std`` is None: the time
        constants are found by search, their uncertainty is not propagated.
    """
    tt, temp, z = _check(t, temperature, z_out)
    if kind not in KINDS:
        raise BadInputError(f"kind must be one of {KINDS}; got {kind!r}")
    terms = tuple(terms)
    if any(x not in TERMS for x in terms):
        raise BadInputError(f"terms must be among {TERMS}; got {terms}")
    terms = tuple(x for x in TERMS if x in terms)
    mask = np.ones(tt.shape, dtype=bool) if use is None else np.asarray(use, dtype=bool)
    if mask.shape != tt.shape or mask.sum() < order + 2 + len(terms):
        raise BadInputError("use must be (K,) bool selecting enough samples to fit")
    if base is not None and reference is None:
        raise BadInputError(
            "with a base calibration (base=), give the temperature it was made at (reference=)"
        )
    if base is None and z.shape[1] != 3:
        raise BadInputError(
            "a static fit without a base calibration needs N = 3 axes: for N > 3 give the "
            "calibration made at T_0 (base=)"
        )
    _require_span(temp[mask], order, temperature_unit)
    prob = _Problem(tt, temp, z, mask, order, terms, n_bands, weighting)
    if prob.band.occupied < order + 1:
        raise BadInputError(
            f"the temperatures fill only {prob.band.occupied} of {n_bands} bands: a "
            f"polynomial of order {order} needs at least {order + 1}"
        )
    first = prob.solve(None, 0.1 * prob.span if "gradient" in terms else None, reference)
    n_used = int(mask.sum())
    sigma0 = np.sqrt(np.einsum("ki,ki->i", first["resid"], first["resid"]) / n_used)
    norm = 1.0 / np.maximum(sigma0, np.finfo(float).tiny) ** 2
    steps = np.diff(tt)
    h = float(np.median(steps[steps > 0])) if np.any(steps > 0) else 1.0
    tau = None
    slow_default = 0.1 * prob.span if "gradient" in terms else None
    if lag:
        tau = _search(
            lambda v: prob.cost(prob.solve(v, slow_default, reference), norm), h, prob.span
        )
    tau_slow = None
    if "gradient" in terms:
        lo, frac = SLOW_GRID
        hi = max(frac * prob.span, 2 * lo)
        tau_slow = _search(lambda v: prob.cost(prob.solve(tau, v, reference), norm), lo, hi)
        if lag:  # the two time constants trade off: the die's again at the slow one found
            tau = _search(
                lambda v: prob.cost(prob.solve(v, tau_slow, reference), norm), h, prob.span
            )
    sol = prob.solve(tau, tau_slow, reference)
    return _result(prob, sol, kind, order, tau, tau_slow, base, temperature_unit, weighting)


def _result(
    prob: _Problem,
    sol: dict[str, Any],
    kind: str,
    order: int,
    tau: float | None,
    tau_slow: float | None,
    base: Any,
    temperature_unit: str,
    weighting: str,
) -> ThermalFit:
    p1 = order + 1
    n = prob.z.shape[1]
    coef = sol["coef"]
    design, w, r = sol["design"], prob.w, sol["resid"]
    a = design.T @ (design * w[:, None])
    b = design.T @ (design * (w * w)[:, None])
    try:
        a_inv = np.linalg.inv(a)
    except np.linalg.LinAlgError as exc:
        raise BadInputError(
            f"the data cannot separate the terms {prob.terms} from a polynomial of order "
            f"{order} (use fewer terms or a run that heats and cools)"
        ) from exc
    s = a_inv @ b @ a_inv
    k = design.shape[0]
    dof = k - 2 * design.shape[1] + float(np.trace(s @ (design.T @ design)))
    if dof <= 0.5:
        raise BadInputError(f"{k} samples cannot support this model with an uncertainty")
    rss = np.einsum("ki,ki->i", r, r)
    floor = np.finfo(np.float64).eps * max(float(np.abs(prob.z).max()), 1.0)
    sigma = np.maximum(np.sqrt(rss / dof), floor)
    unit = sol["unit"]
    cov_unit = s * np.outer(unit, unit)  # per unit noise variance, T units
    j = len(prob.terms)
    bias = coef[:p1].copy()
    matrix = np.eye(3)[np.newaxis]
    if kind == "accelerometer":
        bias[0] = 0.0
    if base is not None:
        bias[0] = np.asarray(base.b, dtype=np.float64)
        matrix = np.asarray(base.M, dtype=np.float64)[np.newaxis].copy()
    dyn = None if sol["dyn"] is None else sol["dyn"].with_coefficients(coef[p1:])
    nb, nm = p1 * n, 3 * n
    size = nb + nm + j * n
    cov = np.zeros((size, size))
    # model layout: b_k[i] at k n + i; M_0 fixed; dynamics term m at nb + nm + m n + i
    pos = [list(range(i, nb, n)) + [nb + nm + m * n + i for m in range(j)] for i in range(n)]
    for i in range(n):
        idx = np.asarray(pos[i])
        cov[np.ix_(idx, idx)] = sigma[i] ** 2 * cov_unit
    held0 = kind == "accelerometer" or base is not None
    if held0:
        cov[:n, :] = 0.0
        cov[:, :n] = 0.0
    fixed: tuple[str, ...] = (
        ("b_0 and M_0 from base",) if base is not None else ("M_0",) + (("b_0",) if held0 else ())
    )
    model = ThermalModel(
        bias,
        matrix,
        sol["ref"],
        sol["low"],
        sol["high"],
        kind=kind,
        temperature_unit=temperature_unit,
        tau=tau,
        covariance=cov,
        fixed=fixed,
        dynamics=dyn,
    )
    groups = prob.groups
    g = groups.n
    group_sum = np.stack(
        [np.bincount(groups.index, r[:, i], minlength=g) for i in range(n)], 1
    ).astype(np.float64)
    group_count = np.bincount(groups.index, minlength=g).astype(float)
    hyst = hysteresis(group_sum, group_count, sigma)
    band = prob.band
    notes = list(hyst.notes(tau is not None))
    words = {"gradient": "the gradient to a slow state", "rate": "the rate", "branch": "the branch"}
    if prob.terms:
        notes.append(
            "dynamic terms: "
            + ", ".join(words[x] for x in prob.terms)
            + (f" (tau_slow = {tau_slow:.4g} s)" if tau_slow is not None else "")
            + "; their time constants were searched, their std is not propagated"
        )
    return ThermalFit(
        model=model,
        sigma=sigma,
        **residual_figures(r, band_means(group_sum, band)),
        bands=band,
        weighting=weighting,
        tau_std=None,
        hysteresis=hyst,
        undetermined=_undetermined(kind, base is not None),
        notes=tuple(notes),
        n_samples=int(k),
    )
