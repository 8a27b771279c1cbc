"""Choosing a temperature model by cross-validation that leaves out whole sweeps.

A heating or a cooling run through the temperature range is one *sweep*
(:func:`sweeps`). Each candidate (polynomial order, the thermal lag, the dynamic
terms of :mod:`imukit.thermal.dynamics`: gradient to a slow state, rate, branch)
is fitted on every sweep but one and judged on the one left out: the RMS of the
held-out outputs about the candidate's prediction. A sample's neighbours in time
share its die temperature and gradient, so leaving out single samples would judge
a model on data it has in effect seen; a whole sweep is data it has not. The
thermometer is read throughout (the states of the held-out sweep are those of the
whole record); only the outputs are held out.

A record longer than :data:`MAX_POINTS` samples is fitted on block means (the
blocks far shorter than any time constant judged) and judged on every held-out
sample, so that the choice costs the same on a day-long record.

The rule (:func:`cross_validate`, :func:`choose`): the candidates are ordered by
their number of parameters per axis (a time constant counts one); the chosen one
is the simplest whose score is within the uncertainty of the best score: the
standard error of the paired per-sweep difference of the two, and never less
than :data:`TIE` of the best. A richer model must beat a simpler one by more than
the spread of its own advantage from sweep to sweep.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from imukit._arrays import FloatArray
from imukit.errors import DataError, ImukitError
from imukit.thermal.dynamics_fit import fit_dynamics
from imukit.thermal.fit import ThermalFit, thermal
from imukit.thermal.hysteresis import direction
from imukit.thermal.model import ThermalModel

TIE = 0.01
"""Candidates whose held-out score is within this fraction of the best tie (the floor of
the uncertainty); the simplest of them is chosen."""
RULE = (
    "the simplest candidate whose held-out score is within the standard error of its "
    "per-sweep difference to the best score (and at least within 1 % of the best)"
)
"""The selection rule in words (printed, and kept in the calibration file)."""
TERM_FAMILIES: tuple[tuple[bool, tuple[str, ...]], ...] = (
    (True, ()),
    (False, ("rate",)),
    (False, ("branch",)),
    (False, ("gradient",)),
    (True, ("gradient",)),
    (False, ("gradient", "rate", "branch")),
)
"""(lag, terms) of the candidates :func:`choose` adds to the chosen polynomial order."""


def sweeps(t: FloatArray, temperature: FloatArray) -> npt.NDArray[np.intp]:
    """(K,) the sweep of every sample: 0, 1, ... in time order, -1 for neither.

    A sweep is a maximal run of samples heating (or cooling), as
    :func:`imukit.thermal.hysteresis.direction` judges each sample; samples that
    do neither (a soak at one temperature, a turn-around) belong to no sweep.
    """
    d = direction(np.asarray(t, dtype=np.float64), np.asarray(temperature, dtype=np.float64))
    out = np.full(d.shape, -1, dtype=np.intp)
    label, previous = -1, 0.0
    for k, v in enumerate(d):
        if v != 0.0:
            if v != previous:
                label += 1
            out[k] = label
            previous = v
    return out


@dataclass(frozen=True)
class Candidate:
    """One candidate model and its held-out score.

    Attributes
    ----------
    order
        Degree of the bias polynomial.
    lag
        Whether the thermal lag was estimated.
    held_out_rms
        (N,) RMS of the held-out outputs about the candidate's prediction, pooled over
        the folds (output units); NaN where a fold could not be fitted.
    failed
        Why a fold could not be fitted (empty when every fold was).
    terms
        The dynamic terms (:data:`imukit.thermal.dynamics.TERMS`), empty for a polynomial.
    fold_scores
        (F,) per left-out sweep, the mean over the axes of its RMS (output units).
    """

    order: int
    lag: bool
    held_out_rms: FloatArray
    failed: str = ""
    terms: tuple[str, ...] = ()
    fold_scores: tuple[float, ...] = ()

    @property
    def score(self) -> float:
        """Mean over the axes of :attr:`held_out_rms` (inf when a fold failed)."""
        return float(np.mean(self.held_out_rms)) if not self.failed else math.inf

    @property
    def name(self) -> str:
        """E.g. ``order 3 + lag + gradient``."""
        return " + ".join([f"order {self.order}", *(["lag"] if self.lag else []), *self.terms])

    @property
    def model(self) -> str:
        """The ``--model`` value of this candidate's family (``polynomial``, ``lag+gradient``)."""
        return "+".join([*(["lag"] if self.lag else []), *self.terms]) or "polynomial"

    @property
    def complexity(self) -> int:
        """Parameters per axis: p + 1 coefficients, one per term, one per time constant."""
        return self.order + 1 + len(self.terms) + int(self.lag) + int("gradient" in self.terms)


def paired_std(a: Candidate, b: Candidate) -> float:
    """Standard error of ``a.score - b.score`` from their per-sweep scores (0 for one fold)."""
    d = np.asarray(a.fold_scores) - np.asarray(b.fold_scores)
    if d.size < 2:
        return 0.0
    return float(np.std(d, ddof=1) / math.sqrt(d.size))


@dataclass(frozen=True)
class Selection:
    """The candidates, their held-out scores, the one chosen and why."""

    candidates: tuple[Candidate, ...]
    chosen: Candidate
    n_sweeps: int
    preferred: Candidate | None = None
    """The rule's choice over every candidate when :attr:`chosen` was restricted to
    one order (None: :attr:`chosen` is it)."""

    @property
    def best(self) -> Candidate:
        """The candidate with the smallest held-out score (among those of the chosen
        one's order when the order was given).
        """
        pool = self.candidates
        if self.preferred is not None:
            pool = tuple(c for c in pool if c.order == self.chosen.order)
        return min(pool, key=lambda c: c.score)

    def why(self, unit: str) -> str:
        """Why :attr:`chosen` won, in words."""
        best, c = self.best, self.chosen
        if c is best:
            simpler = [x for x in self.candidates if x.complexity < c.complexity and not x.failed]
            if not simpler:
                return f"{c.name} holds the left-out sweeps best and is the simplest candidate"
            nxt = min(simpler, key=lambda x: x.score)
            margin = max(paired_std(nxt, c), TIE * c.score)
            return (
                f"{c.name} holds the left-out sweeps best ({c.score:.3g} {unit}); the best "
                f"simpler candidate, {nxt.name}, is worse by {nxt.score - c.score:.3g}, more "
                f"than the uncertainty of that difference ({margin:.2g})"
            )
        margin = max(paired_std(c, best), TIE * best.score)
        return (
            f"{c.name} is the simplest candidate within the uncertainty of the best, "
            f"{best.name} ({c.score:.3g} against {best.score:.3g} {unit}: a difference of "
            f"{c.score - best.score:.2g} <= {margin:.2g}, the standard error of the per-sweep "
            "differences or 1 % of the best)"
        )

    def table(self, unit: str) -> list[str]:
        """The candidates as lines of text, the chosen one marked ``*`` (and ``+`` the
        rule's choice over all orders when the order was given).
        """
        lines = [
            f"  model (held out: each of {self.n_sweeps} sweeps in turn)  "
            f"RMS per axis [{unit}]; score (mean) +/- std of its difference to the best"
        ]
        best = self.best
        for c in sorted(self.candidates, key=lambda x: (x.complexity, x.lag, x.order)):
            mark = "*" if c is self.chosen else ("+" if c is self.preferred else " ")
            if c.failed:
                figures = c.failed
            else:
                figures = ", ".join(f"{x:.3g}" for x in c.held_out_rms)
                spread = "(best)" if c is best else f"+/- {paired_std(c, best):.2g}"
                figures += f"; {c.score:.4g} {spread}"
            lines.append(f"  {mark} {c.name:<34} {figures}")
        return lines


MAX_POINTS = 20_000
"""A longer record is fitted on block means of at most this many blocks (each far shorter
than any time constant judged: 1/20000 of the run) and judged on every held-out sample."""


@dataclass(frozen=True)
class _Fitting:
    """The samples the candidates are fitted on: the record, or its block means."""

    t: FloatArray
    temp: FloatArray
    z: FloatArray
    label: npt.NDArray[np.intp]  # -2: a block holding samples of two sweeps (never fitted)


def _fitting(
    t: FloatArray, temp: FloatArray, z: FloatArray, label: npt.NDArray[np.intp]
) -> _Fitting:
    k = t.size
    if k <= MAX_POINTS:
        return _Fitting(t, temp, z, label)
    b = -(-k // MAX_POINTS)
    m = k // b
    cut = m * b

    def mean(a: FloatArray) -> FloatArray:
        return np.asarray(a[:cut].reshape(m, b, *a.shape[1:]).mean(axis=1))

    lab = label[:cut].reshape(m, b)
    same = np.all(lab == lab[:, :1], axis=1)
    return _Fitting(mean(t), mean(temp), mean(z), np.where(same, lab[:, 0], -2))


def _judge(
    t: FloatArray,
    temp: FloatArray,
    z: FloatArray,
    label: npt.NDArray[np.intp],
    n_sweeps: int,
    *,
    kind: str,
    order: int,
    lag: bool,
    terms: tuple[str, ...],
    temperature_unit: str,
) -> Candidate:
    sq = np.zeros(z.shape[1])
    count = 0
    folds: list[float] = []
    f = _fitting(t, temp, z, label)
    for s in range(n_sweeps):
        test = label == s
        train = ~test
        use = (f.label != s) & (f.label != -2)
        try:
            if not lag and not terms:
                fit = thermal(
                    f.t[use],
                    f.temp[use],
                    f.z[use],
                    kind=kind,
                    order=order,
                    temperature_unit=temperature_unit,
                )
                pred = fit.model.bias_at(temp).values
            else:
                fit = fit_dynamics(
                    f.t,
                    f.temp,
                    f.z,
                    kind=kind,
                    order=order,
                    lag=lag,
                    terms=terms,
                    use=use,
                    temperature_unit=temperature_unit,
                )
                pred = fit.model.bias_at(temp, t).values
        except ImukitError as exc:
            return Candidate(
                order, lag, np.full(z.shape[1], np.nan), f"sweep {s} left out: {exc}", terms
            )
        # the level c_0 (gravity for an accelerometer) from the training samples
        level = np.mean(z[train] - pred[train], axis=0)
        r = z[test] - pred[test] - level
        sq += np.einsum("ki,ki->i", r, r)
        count += int(test.sum())
        folds.append(float(np.mean(np.sqrt(np.mean(r**2, axis=0)))))
    return Candidate(order, lag, np.sqrt(sq / count), "", terms, tuple(folds))


@dataclass(frozen=True)
class _Run:
    """The record the candidates are judged on, its sweeps labelled (:func:`sweeps`)."""

    t: FloatArray
    temp: FloatArray
    z: FloatArray
    label: npt.NDArray[np.intp]
    n_sweeps: int
    kind: str
    temperature_unit: str

    @classmethod
    def of(cls, t: Any, temperature: Any, z_out: Any, kind: str, unit: str) -> _Run:
        tt = np.asarray(t, dtype=np.float64)
        temp = np.asarray(temperature, dtype=np.float64)
        label, n_sweeps = _labels(tt, temp)
        return cls(tt, temp, np.asarray(z_out, dtype=np.float64), label, n_sweeps, kind, unit)

    def judge(self, order: int, lag: bool = False, terms: Sequence[str] = ()) -> Candidate:
        """:func:`_judge` of one candidate on this record."""
        return _judge(
            self.t,
            self.temp,
            self.z,
            self.label,
            self.n_sweeps,
            kind=self.kind,
            order=order,
            lag=lag,
            terms=tuple(terms),
            temperature_unit=self.temperature_unit,
        )


def _labels(t: FloatArray, temp: FloatArray) -> tuple[npt.NDArray[np.intp], int]:
    label = sweeps(t, temp)
    n_sweeps = int(label.max()) + 1
    if n_sweeps < 2:
        raise DataError(
            f"the run holds {max(n_sweeps, 0)} heating or cooling sweep(s): cross-validation "
            "leaves out whole sweeps and needs two or more (heat and cool the sensor)"
        )
    return label, n_sweeps


def _chosen(found: list[Candidate], n_sweeps: int) -> Selection:
    fitted = [c for c in found if not c.failed]
    if not fitted:
        raise DataError(
            f"no candidate model could be fitted with a sweep left out: {found[0].failed}"
        )
    best = min(fitted, key=lambda c: c.score)
    # the simplest candidate within the uncertainty of the best: more terms must earn
    # their place by more than the sweep-to-sweep spread of their advantage
    simplest = min(
        (c for c in fitted if c.score - best.score <= max(paired_std(c, best), TIE * best.score)),
        key=lambda c: (c.complexity, c.lag, c.order),
    )
    return Selection(tuple(found), simplest, n_sweeps)


def cross_validate(
    t: FloatArray,
    temperature: FloatArray,
    z_out: FloatArray,
    *,
    kind: str,
    orders: Sequence[int] = (1, 2, 3, 4, 5),
    lags: Sequence[bool] = (False,),
    families: Sequence[tuple[bool, tuple[str, ...]]] = (),
    temperature_unit: str = "degC",
) -> Selection:
    """Judge each candidate on every sweep left out in turn; choose by the rule.

    Parameters
    ----------
    t, temperature
        (K,) time stamps (s) and thermometer readings (``temperature_unit``).
    z_out
        (K, N) outputs at rest in one pose, output units.
    kind
        ``"accelerometer"`` or ``"gyroscope"``.
    orders, lags
        The polynomial candidates: every order with every lag setting.
    families
        Further ``(lag, terms)`` candidates, each at every order of ``orders``.

    Returns
    -------
    Selection
        Every candidate with its held-out RMS, and the one the rule chooses.

    Raises
    ------
    DataError
        Fewer than two sweeps (nothing to hold out), or no candidate fitted.
    """
    run = _Run.of(t, temperature, z_out, kind, temperature_unit)
    combos = [(lag, ()) for lag in lags] + [f for f in families if f not in [(x, ()) for x in lags]]
    found = [run.judge(order, lag, terms) for lag, terms in combos for order in orders]
    return _chosen(found, run.n_sweeps)


def choose(
    t: FloatArray,
    temperature: FloatArray,
    z_out: FloatArray,
    *,
    kind: str,
    order: int | None = None,
    families: Sequence[tuple[bool, tuple[str, ...]]] = TERM_FAMILIES,
    temperature_unit: str = "degC",
) -> Selection:
    """``--model auto``: the polynomial order first (orders 1-5), then the lag and
    the dynamic terms ``families`` at the chosen order (or at ``order`` when given),
    then, when a family with terms wins, its other orders (the hysteresis a
    polynomial cannot explain blurs the first choice of order); every candidate
    judged by leaving out whole sweeps, the rule choosing among them all (among
    those of ``order`` when given: :attr:`Selection.chosen`; the choice over all is
    then :attr:`Selection.preferred`).

    Raises
    ------
    DataError
        Fewer than two sweeps, or no candidate fitted.
    """
    run = _Run.of(t, temperature, z_out, kind, temperature_unit)
    n_sweeps = run.n_sweeps
    first = cross_validate(
        run.t, run.temp, run.z, kind=kind, orders=(1, 2, 3, 4, 5), temperature_unit=temperature_unit
    )
    p = first.chosen.order if order is None else order
    found = list(first.candidates) + [run.judge(p, lag, terms) for lag, terms in families]
    if order not in (None, 1, 2, 3, 4, 5):
        found.append(run.judge(p))
    overall = _chosen(found, n_sweeps)
    if order is None and (overall.chosen.lag or overall.chosen.terms):
        lag, terms = overall.chosen.lag, overall.chosen.terms
        found += [run.judge(q, lag, terms) for q in (1, 2, 3, 4, 5) if q != overall.chosen.order]
        overall = _chosen(found, n_sweeps)
    if order is None:
        return overall
    mine = _chosen([c for c in found if c.order == p], n_sweeps)
    return Selection(tuple(found), mine.chosen, n_sweeps, overall.chosen)


def fit_candidate(
    t: FloatArray,
    temperature: FloatArray,
    z_out: FloatArray,
    candidate: Candidate,
    **options: object,
) -> ThermalFit:
    """The candidate fitted on the whole run (``options``: those of
    :func:`imukit.thermal.fit.thermal`: kind, reference, base, temperature_unit, ...).
    """
    if not candidate.terms:
        return thermal(t, temperature, z_out, order=candidate.order, lag=candidate.lag, **options)  # type: ignore[arg-type]
    return fit_dynamics(
        t,
        temperature,
        z_out,
        order=candidate.order,
        lag=candidate.lag,
        terms=candidate.terms,
        **options,  # type: ignore[arg-type]
    )


def held_out_of(
    model: ThermalModel,
    t: FloatArray,
    temperature: FloatArray,
    z_out: FloatArray,
    z_in: FloatArray | None = None,
) -> FloatArray:
    """(N,) the held-out RMS of a given model (a truth, a stored model), judged as
    the candidates are: each sweep's outputs about the model's prediction, the level
    taken from the other sweeps, pooled over the sweeps (output units). With the
    constant input ``z_in`` (3,) the prediction is the forward map ``M(T) z_in + b(T)``
    (a truth whose scale factor changes with temperature), else ``b(T)``.

    Raises
    ------
    DataError
        Fewer than two sweeps.
    """
    tt = np.asarray(t, dtype=np.float64)
    temp = np.asarray(temperature, dtype=np.float64)
    z = np.asarray(z_out, dtype=np.float64)
    label, n_sweeps = _labels(tt, temp)
    if z_in is None:
        pred = model.bias_at(temp, tt).values
    else:
        zin = np.broadcast_to(np.asarray(z_in, dtype=np.float64), (tt.size, 3))
        pred = model.forward(zin, temp, tt).values
    sq = np.zeros(z.shape[1])
    count = 0
    for s in range(n_sweeps):
        test = label == s
        level = np.mean(z[~test] - pred[~test], axis=0)
        r = z[test] - pred[test] - level
        sq += np.einsum("ki,ki->i", r, r)
        count += int(test.sum())
    return np.asarray(np.sqrt(sq / count))
