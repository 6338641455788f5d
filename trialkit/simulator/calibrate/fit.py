"""The fit: identifiability before runs are spent, the optimiser, intervals, the verdicts.

:func:`fit_segments` (one or several segments fitted jointly, one parameter set) does, in order:

1. **Identifiability at the start** (:func:`identify_start`). The Jacobian J of the SE-scaled
   residual rows by central differences (step :data:`IDENTIFY_STEP` = 0.05 in fitting coordinates,
   ±5 % of a log parameter): 2n + 1 simulations in one parallel batch, the centre also fixing the
   rows' standard errors (:meth:`.objective.Objective.set_noise`). From it
   :func:`.identify.identifiability` says per parameter ``identified`` / ``only in combination`` /
   ``not identified`` (marginal σ_log ≤ ln 2/1.96: a 95 % interval within ×/÷ 2), with the targets
   that carry its information and the **candidates** that would identify it: the targets the
   segments have but the fit leaves out (weight 0), and the means the model simulates but the trial
   did not log (the towed body's or the lead fish's depth, the tow tension), each with a typical
   sensor's standard error.
2. **Held parameters.** While a parameter is not identified (unless named in ``free_anyway``),
   the worst one (not identified before only-in-combination, then the largest conditional σ) is
   held at its configured value and the others are judged again without it (no new runs): holding
   one of a traded-off pair lets the other be fitted, given it. Held parameters are listed with
   their verdict, reason and suggestions; they are never written as fitted.
3. **The fit.** An optional scrambled-Sobol start scan (×/÷ 1.4 around the start), then
   :func:`scipy.optimize.least_squares` (trust-region reflective, bounded, forward differences of
   3 %) with the SEs held fixed; the SEs are recomputed at its optimum and one more pass follows.
4. **Intervals** (:func:`intervals`): profile-likelihood intervals (:func:`.profile.profile_intervals`,
   the nuisances re-fitted at every point, their Jacobian columns by the same runner) within an
   evaluation budget; where it runs out, the profile of a quadratic surrogate
   (:func:`.profile.quadratic_surrogate`, 1 + 2n + n(n−1)/2 runs) whose crossings are then checked
   with true runs (and moved by a secant where the true Δχ² disagrees), marked ``surrogate``;
   without even that budget, the Wald interval from J (``Wald``). A poor fit (p < 0.05) scales
   Δχ² by s² = χ²/ν (stated). The verdict after the fit (:data:`IDENTIFIED_WITHIN`): identified
   (95 % within ±15 %), constrained (bounded, wider), or not identified (one-sided or unbounded:
   it is then held too and the rest fitted again, once). The held parameters' own uncertainty
   (each taken as known to ×/÷ 2) is carried into the fitted ones' intervals (:func:`consider`).
5. **Validation** (:mod:`.validation`): the same rows, SEs and χ² on held-out segments, one verdict.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.optimize
import scipy.stats

from ...errors import ConfigError
from ..parallel import Runner
from . import identify
from .errors import CalibrationError
from .features import Band, SegmentData
from .model import Model
from .objective import PENALTY, Objective
from .parameters import (
    DEFAULT_PARAMETERS,
    PHYSICAL_BOUNDS,
    Parameters,
    ParamSpec,
    param_specs,
    parse_bounds,
    parse_weights,
)
from .profile import (
    BudgetExhausted,
    ProfileInterval,
    ProfileResult,
    profile_intervals,
    quadratic_surrogate,
)
from .residuals import TARGETS, Residuals, combine

FloatArray = npt.NDArray[np.float64]

SCAN_RADIUS = math.log(1.4)
"""Half-width of the start scan in fitting coordinates (each parameter ×/÷ 1.4 around the start)."""

STEP_SCALE = 0.2
"""``x_scale`` of the optimiser in fitting coordinates (log space, 0 at the start): its first trust
region allows about a 20 % change of each parameter, so the first step cannot leap into a distant
valley of the misfit; the region grows while steps succeed."""

IDENTIFY_STEP = identify.DEFAULT_STEP
"""Central-difference step of the identifiability Jacobian in fitting coordinates (±5 %)."""
FD_STEP = 0.03
"""Forward-difference step of the optimiser's and the profile's Jacobians (3 %)."""
INTERVAL_EVALS_PER_PARAMETER = 60
"""Default budget of simulator runs for the intervals, per fitted parameter (per segment)."""
INNER_OPTIONS: dict[str, Any] = {"ftol": 1e-3, "xtol": 1e-3, "gtol": 1e-8}
"""Tolerances of the profile's inner fits (χ² to 0.1 % relative, u to 0.1 %)."""
ROOT_TOLERANCE = 0.02
"""A profile crossing is accepted when √Δχ² is within 2 % of √q (Δχ² within ±4 %: the interval's
end within about 2 % of its half-width)."""
VERIFY_TOLERANCE = 0.15
"""A surrogate's crossing is confirmed when the true √Δχ² there is within this fraction of √q."""
LEVEL = 0.95
"""Confidence level of the intervals and of the validation verdict."""
IDENTIFIED_WITHIN = 0.15
"""A fitted parameter is **identified** when its 95 % interval lies within ±15 % of the estimate
(×/÷ 1.15 for a log parameter; for one whose range spans 0, ±15 % of max(|value|, a tenth of its
range)); **constrained** when the interval is bounded but wider (fitted and written, with its
interval); **not identified** when the profile stays below the threshold up to a bound (it is then
held and the others fitted again)."""


# =================================================================================================
# Results
# =================================================================================================
@dataclass
class FittedParameter:
    """One fitted parameter.

    Attributes
    ----------
    name
        The configuration key.
    start, value, sigma
        Start, fitted value and the covariance's 1σ (the key's unit; scaled as the intervals).
    ci95
        The 95 % interval as numbers (the key's unit): an open side is its bound.
    lower, upper
        The bounds (the key's unit).
    identifiable
        The fit identifies it: its 95 % interval within ±15 % (:data:`IDENTIFIED_WITHIN`).
    at_bound
        The fitted value sits on a bound.
    interval
        The interval as the profile gives it: ``"[a, b]"``, ``"≥ a"``, ``"≤ b"``,
        ``"unbounded within [lo, hi]"``.
    method
        ``"profile"``, ``"surrogate"`` (its ends checked with true runs) or ``"Wald"``.
    verdict
        ``"identified"`` (95 % within ±15 %), ``"constrained"`` (bounded, wider) or
        ``"not identified"`` (only with ``free_anyway``; otherwise it is held).
    reason
        Why, in one phrase.
    """

    name: str
    start: float
    value: float
    sigma: float
    ci95: tuple[float, float]
    lower: float
    upper: float
    identifiable: bool
    at_bound: bool
    interval: str = ""
    method: str = ""
    verdict: str = ""
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """The parameter as JSON-ready values."""
        return {"name": self.name, "start": self.start, "value": self.value, "sigma": self.sigma,
                "ci95": list(self.ci95), "interval": self.interval, "method": self.method,
                "bounds": [self.lower, self.upper], "identifiable": self.identifiable,
                "verdict": self.verdict, "reason": self.reason, "at_bound": self.at_bound}


@dataclass
class HeldParameter:
    """A parameter held at its configured value because the data cannot identify it.

    Attributes
    ----------
    name
        The configuration key.
    value
        The configured value it is held at (the key's unit).
    verdict
        ``"not identified"`` or ``"only in combination"`` (before the fit), or ``"not identified by
        the fit"`` (its profile after a fit).
    reason
        Why, in words (the identifiability analysis' reason).
    suggestions
        Candidate targets with the marginal σ_log each would give and whether it would identify it.
    sigma_consider
        The 1σ [fitting units; ln for a log parameter] its held value is taken to have when its
        uncertainty is carried into the fitted parameters (:func:`consider`): :data:`CONSIDER_SIGMA`
        (×/÷ 2 at 95 %) before a fit; for one a fit constrained but did not identify, its
        configured value's distance from that fit's estimate and the fit's 1σ in quadrature.
    fitted_value, ci95, interval
        For one a fit constrained but did not identify: the fit's estimate, its 95 % interval
        as numbers and as text (the key's unit); ``None``/``""`` otherwise.
    """

    name: str
    value: float
    verdict: str
    reason: str
    suggestions: list[dict[str, Any]] = field(default_factory=list)
    sigma_consider: float = identify.SIGMA_IDENTIFIED
    fitted_value: float | None = None
    ci95: tuple[float, float] | None = None
    interval: str = ""

    @property
    def identifiable(self) -> bool:
        """Always False: a held parameter is not identified by these data."""
        return False

    def would_identify(self) -> str | None:
        """The first candidate target that would identify it, or ``None``."""
        return next((s["target"] for s in self.suggestions if s.get("identifies")), None)

    def comment(self) -> str:
        """The FITTED.toml comment line for it: value, reason, what would identify it."""
        by = self.would_identify()
        tail = (f"; would be identified by {by}" if by else
                "; no candidate target would identify it")
        reason = self.reason.split("; would be identified with")[0]
        reason = reason.split("; none of the candidate targets would identify it")[0]
        return (f"# {self.name} = {self.value:.6g} held at its configured value: {self.verdict} "
                f"({reason}){tail}")

    def to_dict(self) -> dict[str, Any]:
        """The held parameter as JSON-ready values."""
        return {"name": self.name, "value": self.value, "verdict": self.verdict,
                "reason": self.reason, "suggestions": self.suggestions,
                "would_be_identified_by": self.would_identify(),
                "sigma_consider": self.sigma_consider, "fitted_value": self.fitted_value,
                "ci95": None if self.ci95 is None else list(self.ci95),
                "interval": self.interval}


@dataclass
class SegmentMisfit:
    """Misfit and χ² per target on one segment, before and after.

    Attributes
    ----------
    label
        The segment, ``"T0:T1"`` seconds from the trial's start.
    t0, t1
        The segment [s] on the glider's clock.
    before, after
        Target → misfit in the target's unit (:data:`~trialkit.simulator.calibrate.residuals.TARGETS`;
        the RMS over a PSD target's rows), ``cost`` (½χ²) and ``chi2``, with the starting and the
        fitted parameters.
    speed_mps
        The segment's mean tow speed [m/s].
    band
        Its excited band.
    chi2_before, chi2_after
        Target → χ² of its rows [–] (every target with rows, fitted or not).
    rows
        Target → number of rows.
    fitted_targets
        The targets in the fit's χ² (weight > 0).
    chi2_predictive
        A held-out segment's χ² with the fitted parameters' own uncertainty counted
        (:mod:`.validation`), or ``None``.
    """

    label: str
    t0: float
    t1: float
    before: dict[str, float]
    after: dict[str, float]
    speed_mps: float
    band: Band
    chi2_before: dict[str, float] = field(default_factory=dict)
    chi2_after: dict[str, float] = field(default_factory=dict)
    rows: dict[str, int] = field(default_factory=dict)
    fitted_targets: list[str] = field(default_factory=list)
    chi2_predictive: float | None = None

    @property
    def chi2(self) -> float:
        """χ² of the fitted targets with the fitted parameters [–]."""
        return float(sum(self.chi2_after.get(t, 0.0) for t in self.fitted_targets))

    @property
    def n_rows(self) -> int:
        """Rows of the fitted targets."""
        return int(sum(self.rows.get(t, 0) for t in self.fitted_targets))

    def to_dict(self) -> dict[str, Any]:
        """The misfits as JSON-ready values."""
        return {"label": self.label, "t0": self.t0, "t1": self.t1, "before": self.before,
                "after": self.after, "speed_mps": self.speed_mps, "band": self.band.to_dict(),
                "chi2": {t: {"before": self.chi2_before.get(t), "after": self.chi2_after.get(t),
                             "rows": self.rows[t], "fitted": t in self.fitted_targets}
                         for t in self.rows},
                "chi2_total": self.chi2, "rows_total": self.n_rows,
                "chi2_predictive": self.chi2_predictive}


def misfit_of(label: str, seg: SegmentData, before: Residuals, after: Residuals,
              weights: Mapping[str, float]) -> SegmentMisfit:
    """A :class:`SegmentMisfit` from the residuals with the start and the fitted parameters.

    Parameters
    ----------
    label
        The segment's label.
    seg
        The segment.
    before, after
        Its residuals (every target weighted 1, so every target's χ² is there).
    weights
        The fit's effective weights (which targets are in its χ²).
    """
    fitted = [t for t in after.rows if weights.get(t, 0.0) > 0]
    return SegmentMisfit(label, seg.t0, seg.t1, dict(before.misfit), dict(after.misfit),
                         seg.drive.speed, seg.band, dict(before.chi2), dict(after.chi2),
                         dict(after.rows), fitted)


@dataclass
class Chi2:
    """The fit's χ²: per target and overall, with its degrees of freedom.

    Attributes
    ----------
    per_target
        Target → (χ² [–], rows).
    total
        χ² of the fitted vector [–].
    rows
        Its rows m.
    dof
        ν = m − n (n the fitted parameters).
    p_value
        P(χ²_ν ≥ χ²) [–].
    scaled, scale_factor, scale_reason
        Whether the intervals were scaled by s² = χ²/ν, s² (1 when not), and why.
    weights_are_unit
        Every fitted target has weight 1 (otherwise the sum is no χ²).
    """

    per_target: dict[str, tuple[float, int]]
    total: float
    rows: int
    dof: int
    p_value: float
    scaled: bool = False
    scale_factor: float = 1.0
    scale_reason: str = ""
    weights_are_unit: bool = True

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {"per_target": {k: {"chi2": v[0], "rows": v[1]} for k, v in self.per_target.items()},
                "total": self.total, "rows": self.rows, "dof": self.dof, "p_value": self.p_value,
                "scaled": self.scaled, "scale_factor": self.scale_factor,
                "scale_reason": self.scale_reason, "weights_are_unit": self.weights_are_unit}

    def text(self) -> str:
        """Two lines: per target, and overall with the scaling stated."""
        per = ", ".join(f"{k} {v[0]:.3g} ({v[1]})" for k, v in self.per_target.items())
        head = f"χ² per target (rows): {per}"
        tail = (f"χ² = {self.total:.4g} for ν = {self.dof} (p = {self.p_value:.3g}); "
                + (f"intervals scaled by s² = {self.scale_factor:.3g}: {self.scale_reason}"
                   if self.scaled else f"intervals not scaled: {self.scale_reason}"))
        if not self.weights_are_unit:
            tail += " (weights other than 1: the sum is no χ²)"
        return head + "\n" + tail


@dataclass
class SegmentFit:
    """The outcome of :func:`fit_segments`.

    Attributes
    ----------
    values
        Key → fitted value (the key's unit) of the identified parameters: what FITTED.toml
        writes; held (and constrained) parameters are not in it.
    parameters
        Fitted parameters with their intervals and verdicts.
    held
        Parameters held at their configured values.
    flat_directions
        Unpinned directions of parameter space at the start: ``{"name", "sigma_log", "components"}``.
    fit
        Misfits on the first segment, before and after.
    validation
        Misfits on the validation segments (filled by the caller).
    converged, message, evaluations, iterations
        The optimiser's outcome and the number of simulator runs.
    residual_sigma
        s = √(χ²/ν) [–].
    timing
        Wall-clock split [s]: ``total_s``, ``simulation_s``, ``simulation_compute_s``, ``other_s``,
        ``identify_s``, ``fit_s``, ``intervals_s``.
    identifiability
        The analysis at the start (:meth:`.identify.Identifiability.to_dict`).
    identifiability_text
        The same as a table.
    chi2
        The fit's χ² (:class:`Chi2`).
    fits
        Misfits on every fitted segment.
    profile
        How the intervals were computed (:meth:`.profile.ProfileResult.to_dict`), or ``None``.
    noise
        Per fitted segment, the rows' SEs and how they came about.
    considered
        Per fitted parameter, the 1σ [log units] the held parameters' uncertainty adds to it,
        and each held parameter's part (:func:`consider`).
    covariance, free_specs, v_hat
        The fitted parameters' covariance in fitting coordinates (scaled as the intervals, the
        held parameters' part included), their specs and best fit: what a held-out segment's
        prediction is uncertain by (:mod:`.validation`).
    joint_values
        Every parameter free in the final fit at its estimate (the identified ones, and those
        the fit constrained but did not identify, which are listed as held): the fit the
        validation judges.
    """

    values: dict[str, float]
    parameters: list[FittedParameter]
    held: list[HeldParameter]
    flat_directions: list[dict[str, Any]]
    fit: SegmentMisfit
    validation: list[SegmentMisfit]
    converged: bool
    message: str
    evaluations: int
    iterations: int
    residual_sigma: float
    timing: dict[str, float]
    identifiability: dict[str, Any] = field(default_factory=dict)
    identifiability_text: str = ""
    chi2: Chi2 | None = None
    fits: list[SegmentMisfit] = field(default_factory=list)
    profile: dict[str, Any] | None = None
    noise: list[dict[str, Any]] = field(default_factory=list)
    considered: dict[str, dict[str, float]] = field(default_factory=dict)
    covariance: FloatArray | None = field(default=None, repr=False)
    free_specs: list[ParamSpec] = field(default_factory=list, repr=False)
    v_hat: FloatArray | None = field(default=None, repr=False)
    joint_values: dict[str, float] = field(default_factory=dict)


# =================================================================================================
# Identifiability before the fit
# =================================================================================================
@dataclass
class StartAnalysis:
    """The identifiability analysis at the start, and what it decided.

    Attributes
    ----------
    analysis
        Every parameter's verdict (:class:`.identify.Identifiability`).
    free
        Positions of the parameters to fit.
    held
        Those held, with why.
    jac
        J of the fitted rows at the start (m × n, all parameters) [1/coordinate unit].
    labels
        The target of each row.
    runs
        Simulator runs spent.
    """

    analysis: identify.Identifiability
    free: list[int]
    held: list[HeldParameter]
    jac: FloatArray
    labels: list[str]
    runs: int


def _candidate_labels(obj: Objective, u: FloatArray) -> tuple[list[str], dict[str, tuple[float,
                                                                                          float]]]:
    _, labels = obj.candidate_rows(u)
    unlogged = obj.unlogged(u)
    extra = [f"{k} (not logged: a sensor of ±{se:.3g} {TARGETS[k][0]})" for k, (_, se) in
             unlogged.items()]
    return labels + extra, unlogged


def check_free_anyway(free_anyway: Sequence[str], names: Sequence[str]) -> None:
    """Raise :class:`ConfigError` unless every ``free_anyway`` key is among the parameters.

    Parameters
    ----------
    free_anyway
        Keys to fit even when not identified.
    names
        The parameters of the fit.
    """
    unknown = sorted(set(free_anyway) - set(names))
    if unknown:
        raise ConfigError(f"`free_anyway` {unknown[0]}: not among the parameters "
                          f"({', '.join(names)})")


def identify_start(obj: Objective, free_anyway: Sequence[str] = (),
                   step: float = IDENTIFY_STEP) -> StartAnalysis:
    """Identifiability at the start values, before the fit spends its runs; choose what to hold.

    Parameters
    ----------
    obj
        The objective (every parameter free; its SEs are set at the start here).
    free_anyway
        Keys fitted even when the data cannot identify them.
    step
        Central-difference step in fitting coordinates.

    Returns
    -------
    StartAnalysis
    """
    runs0 = obj.runs
    params = obj.params
    u0 = params.u_start()
    lb, ub = params.u_bounds()
    found: dict[str, Any] = {}

    def rows_at(u: FloatArray) -> FloatArray:
        cand, _ = obj.candidate_rows(u)
        got = obj.simulated(u)
        extra = []
        for k, (_, se) in found["unlogged"].items():
            if got is None:
                extra.append(0.0)
            else:
                v = [getattr(f, k) for _, f in got]
                extra.append(float(np.mean([x for x in v if x is not None])) / se)
        return np.concatenate([obj.vector(u), cand, np.array(extra)])

    def batch(points: Sequence[FloatArray]) -> list[FloatArray]:
        # the start and every step in one parallel batch; the start then fixes the SEs
        obj.batch([u0, *points])
        if "unlogged" not in found:
            obj.set_noise(u0)
            found["labels"] = obj.residuals(u0).labels
            found["cand"], found["unlogged"] = _candidate_labels(obj, u0)
        return [rows_at(np.asarray(p)) for p in points]

    est = identify.jacobian(None, u0, step=step, lower=lb, upper=ub, batch=batch)
    if "labels" not in found:  # no parameter: the start alone
        batch([])
    labels: list[str] = found["labels"]
    cand_labels: list[str] = found["cand"]
    m = len(labels)
    jac = est.jac[:m]
    cand = est.jac[m:] if len(cand_labels) else None
    names = params.names
    first = identify.identifiability(jac, names, targets=labels, candidates=cand,
                                     candidate_targets=cand_labels if cand is not None else None)
    free = list(range(len(names)))
    held: list[HeldParameter] = []
    keep = set(free_anyway)
    check_free_anyway(free_anyway, names)
    current = first
    while free:
        bad = [p for p in current.parameters if p.verdict != "identified" and p.name not in keep]
        if not bad:
            break
        worst = max(bad, key=lambda p: (p.verdict == "not identified", p.sigma_conditional,
                                        p.sigma_marginal))
        i = names.index(worst.name)
        others = [names[j] for j in free if j != i]
        note = ("" if worst.verdict == "not identified" else
                f"; held so that {', '.join(others)} can be fitted, given it")
        held.append(HeldParameter(worst.name, params.specs[i].start, worst.verdict,
                                  worst.reason + note, [s.to_dict() for s in worst.suggestions]))
        free.remove(i)
        if not free:
            break
        sub = [names[j] for j in free]
        current = identify.identifiability(
            jac[:, free], sub, targets=labels,
            candidates=None if cand is None else cand[:, free],
            candidate_targets=cand_labels if cand is not None else None)
    return StartAnalysis(first, free, held, jac, labels, obj.runs - runs0)


# =================================================================================================
# Intervals
# =================================================================================================
@dataclass
class IntervalOutcome:
    """The intervals of the fitted parameters and how they were found.

    Attributes
    ----------
    intervals
        One per free parameter, in order.
    methods
        ``"profile"``, ``"surrogate"`` or ``"Wald"`` per parameter.
    notes
        Per parameter, what the method's checks found (surrogate verification).
    result
        The profile result whose scaling and χ² apply.
    v_hat
        The best fit in free coordinates (moved when the profile found a lower minimum).
    consider_cov
        The covariance [fitting units²] the held parameters add (:func:`consider`), or ``None``.
    """

    intervals: list[ProfileInterval]
    methods: list[str]
    notes: list[str]
    result: ProfileResult
    v_hat: FloatArray
    consider_cov: FloatArray | None = None


def _surrogate_profile_at(sur: Any, i: int, t: float, v0: FloatArray, lb: FloatArray,
                          ub: FloatArray) -> FloatArray:
    """The surrogate's nuisance optimum with coordinate ``i`` fixed at ``t`` (full v)."""
    n = len(v0)
    free = [k for k in range(n) if k != i]
    full = v0.copy()
    full[i] = t
    if not free:
        return full

    def f(x: FloatArray) -> FloatArray:
        w = full.copy()
        w[free] = x
        return np.asarray(sur(w), dtype=np.float64)

    def jf(x: FloatArray) -> FloatArray:
        w = full.copy()
        w[free] = x
        return np.asarray(sur.jac(w), dtype=np.float64)[:, free]

    span = ub[free] - lb[free]
    eps = np.where(np.isfinite(span), 1e-10 * span, 0.0)
    x0 = np.clip(full[free], lb[free] + eps, ub[free] - eps)
    sol = scipy.optimize.least_squares(f, x0, jac=jf, bounds=(lb[free], ub[free]), method="trf")
    full[free] = sol.x
    return full


class _Share:
    """One parameter's share of the interval budget (requests counted, cached or not)."""

    def __init__(self, runs: int) -> None:
        self.left = runs

    def spend(self, runs: int) -> None:
        if runs > self.left:
            raise BudgetExhausted
        self.left -= runs


class _QuasiJacobian:
    """The inner fits' Jacobian: the surrogate's, Broyden-corrected along each inner fit.

    The surrogate's Jacobian includes its curvature; the corrections come from the true residuals
    along each inner fit, so an inner step costs one run.
    """

    def __init__(self, obj: Objective, sur: Any, i: int) -> None:
        self.obj, self.sur, self.i = obj, sur, i
        self.prev: tuple[FloatArray, FloatArray, FloatArray] | None = None
        self.corr: FloatArray | None = None

    def __call__(self, v: FloatArray) -> FloatArray:
        v = np.asarray(v, dtype=np.float64)
        j = np.asarray(self.sur.jac(v), dtype=np.float64)
        r = _plain(self.obj, v)  # evaluated just before by the inner fit: from the cache
        if self.prev is not None and self.prev[0][self.i] == v[self.i] and self.corr is not None:
            # the secant condition J·Δx = Δr along the step just taken (Broyden's good update)
            x0, r0, _ = self.prev
            dx = v - x0
            nn = float(dx @ dx)
            if nn > 0:
                self.corr = self.corr + np.outer((r - r0) - (j + self.corr) @ dx, dx) / nn
        else:
            self.corr = np.zeros_like(j)
        jj = j + self.corr
        self.prev = (v.copy(), r.copy(), jj.copy())
        return jj


def intervals(obj: Objective, v_hat: FloatArray, jac: FloatArray, budget: int,
              *, level: float = LEVEL) -> IntervalOutcome:
    """Profile-likelihood intervals of the free parameters within a budget of simulator runs.

    A quadratic surrogate of the residuals is built around the best fit first (1 + 2n + n(n−1)/2
    runs in one parallel batch, design steps the Wald half-widths). Each parameter is then
    profiled on the **true** residuals (every profile point's nuisances re-fitted by least
    squares), the inner fits' Jacobian being the surrogate's corrected along the way by Broyden
    updates from the true residuals (an inner step costs one run); the parameters are profiled in
    parallel threads, each within its share of the budget. A parameter whose share ran out gets
    the surrogate's own profile, its ends checked (and moved by a secant) with true runs
    (``"surrogate"``); with nothing left, the Wald interval (``"Wald"``).

    Parameters
    ----------
    obj
        The objective (free parameters and SEs set).
    v_hat
        The best fit in free coordinates.
    jac
        J at the best fit (m × n_free) [1/coordinate unit]: the Wald covariance, the surrogate's
        design steps, the fallback.
    budget
        Simulator runs allowed (all segments counted).
    level
        Confidence level.

    Returns
    -------
    IntervalOutcome
    """
    specs = [obj.params.specs[i] for i in obj.free]
    n = len(specs)
    names = [s.name for s in specs]
    lb = np.array([s.u_bounds()[0] for s in specs])
    ub = np.array([s.u_bounds()[1] for s in specs])
    from_u = [s.from_u for s in specs]
    r_hat = _plain(obj, v_hat)
    m = len(r_hat)
    chi2_min = float(r_hat @ r_hat)
    cov = identify.covariance(jac)
    ns = max(1, len(obj.segments))
    q0 = float(scipy.stats.chi2.ppf(level, 1))
    sig = np.sqrt(np.clip(np.diag(cov), 0.0, np.inf))
    steps = np.clip(np.where(np.isfinite(sig), math.sqrt(q0) * sig, 1.0), 0.02, 1.0)
    room = np.minimum(v_hat - lb, ub - v_hat)
    steps = np.minimum(steps, np.maximum(room / 2.0, 1e-3))
    sur_runs = (1 + 2 * n + n * (n - 1) // 2) * ns
    methods = ["profile"] * n
    notes = [""] * n

    def wald_all(reason: str) -> IntervalOutcome:
        q = q0
        p_val = float(scipy.stats.chi2.sf(chi2_min, max(m - n, 1)))
        s2 = chi2_min / max(m - n, 1)
        scaled = p_val < 0.05 and s2 > 1
        if scaled:
            q = s2 * float(scipy.stats.f.ppf(level, 1, max(m - n, 1)))
        dummy = [ProfileInterval(nm, specs[i].from_u(float(v_hat[i])), None, None, "budget",
                                 "budget", (specs[i].lo, specs[i].hi), (specs[i].lo, specs[i].hi),
                                 False, False, 0, []) for i, nm in enumerate(names)]
        out = [_wald(dummy[i], specs[i], cov, q, float(v_hat[i]), float(lb[i]), float(ub[i]), i)
               for i in range(n)]
        res = ProfileResult(out, level, q, chi2_min, max(m - n, 1), p_val, scaled,
                            s2 if scaled else 1.0, reason, 0)
        return IntervalOutcome(out, ["Wald"] * n, [reason] * n, res, v_hat)

    if budget < sur_runs + ns:
        return wald_all("budget too small for a profile: the covariance's interval")
    obj.limit = obj.runs + sur_runs
    try:
        def sbatch(points: Sequence[FloatArray]) -> list[FloatArray]:
            obj.batch([obj.full(p) for p in points])
            return [_plain(obj, np.asarray(p)) for p in points]

        sur = quadratic_surrogate(None, v_hat, steps, lower=lb, upper=ub, batch=sbatch)
    except (BudgetExhausted, ValueError):
        return wald_all("no room for the surrogate's design: the covariance's interval")
    finally:
        obj.limit = None
    left = budget - sur_runs
    reserve = 4 * n * ns  # the surrogate's ends checked, for parameters whose share runs out
    share = max((left - reserve) // n, 0)

    def one(i: int) -> ProfileResult:
        sh = _Share(share)
        qj = _QuasiJacobian(obj, sur, i)

        def fun(v: FloatArray) -> FloatArray:
            sh.spend(ns)
            return _plain(obj, v)

        return profile_intervals(fun, v_hat, lb, ub, names=names, from_u=from_u, level=level,
                                 jac=qj, cov=cov, dof=m, scale="auto", which=[i],
                                 inner_options=INNER_OPTIONS, restart=False,
                                 root_tol=ROOT_TOLERANCE)

    par = max(1, min(n, obj.runner.parallelism))
    if par > 1:
        with ThreadPoolExecutor(max_workers=par) as ex:
            results = list(ex.map(one, range(n)))
    else:
        results = [one(i) for i in range(n)]
    first = results[0]
    out = [r.intervals[0] for r in results]
    res = ProfileResult(out, first.level, first.threshold, first.chi2_min, first.dof,
                        first.p_value, first.scaled, first.scale_factor, first.scale_reason,
                        sum(r.nfev for r in results) + sur.nfev, None, False)
    better = [r.better_minimum for r in results if r.better_minimum is not None]
    if better:
        chis = [float(np.sum(_plain(obj, np.asarray(b)) ** 2)) for b in better]
        res.better_minimum = np.asarray(better[int(np.argmin(chis))])
    short = [i for i, iv in enumerate(out) if "budget" in (iv.lower_kind, iv.upper_kind)]
    if short:
        obj.limit = obj.runs + reserve
        try:
            sres = profile_intervals(sur, v_hat, lb, ub, names=names, from_u=from_u, level=level,
                                     jac=sur.jac, dof=m, scale="auto", which=short,
                                     trust_radius=2 * steps, surrogate=True, restart=False)
            for k, i in enumerate(short):
                iv, note = _verify(obj, sur, sres.intervals[k], i, v_hat, lb, ub, chi2_min,
                                   sres.threshold, specs[i])
                out[i] = iv
                methods[i] = "surrogate"
                notes[i] = note
        except (BudgetExhausted, ValueError, np.linalg.LinAlgError):
            # the budget (or a degenerate design) ends it: the covariance's interval
            for i in short:
                if methods[i] == "profile":
                    out[i] = _wald(out[i], specs[i], cov, res.threshold, v_hat[i], lb[i], ub[i],
                                   i)
                    methods[i] = "Wald"
                    notes[i] = "budget exhausted: the covariance's interval"
        finally:
            obj.limit = None
    res.intervals = out
    return IntervalOutcome(out, methods, notes, res, v_hat)


CONSIDER_SIGMA = identify.SIGMA_IDENTIFIED
"""1σ [fitting units; ln for a log parameter] a held parameter's configured value is taken to have
when its uncertainty is carried into the fitted ones (:func:`consider`): ln 2/1.96, "known to ×/÷ 2"
(95 %), the same line the identifiability analysis draws."""


def consider(obj: Objective, v_hat: FloatArray, jac: FloatArray, held: Sequence[int],
             outcome: IntervalOutcome, *, level: float = LEVEL,
             sigmas: Sequence[float] | None = None) -> dict[str, dict[str, float]]:
    """Carry the held parameters' uncertainty into the fitted parameters' intervals.

    A held parameter is not known exactly just because the data cannot identify it: if its
    configured value is off, the fitted ones move to compensate. As in a *consider covariance*
    (orbit determination's treatment of parameters that are not estimated), each held parameter is
    taken as known to :data:`CONSIDER_SIGMA`, its sensitivity columns J_h (forward differences at
    the best fit: one run per held parameter, one batch) give the shift it causes, B = J_f⁺·J_h,
    and the fitted parameters' covariance gains B·Σ_h·Bᵀ. Each found end of an interval is moved
    out to √(d² + (z·σ_c)²) from the estimate (d its distance, σ_c that added 1σ, z the normal
    quantile of ``level``); ends that are open stay open. The outcome is changed in place.

    Parameters
    ----------
    obj
        The objective (free parameters set).
    v_hat
        The best fit in free coordinates.
    jac
        J of the free parameters there (m × n_free) [1/coordinate unit].
    held
        Positions (in the objective's parameter vector) of the held parameters.
    outcome
        The intervals to widen.
    level
        Confidence level of the intervals.
    sigmas
        Each held parameter's 1σ [fitting units] (default :data:`CONSIDER_SIGMA` each;
        :attr:`HeldParameter.sigma_consider`).

    Returns
    -------
    dict
        Fitted parameter → ``{"sigma": σ_c, <held name>: its part}`` [fitting units].
    """
    u = obj.full(v_hat)
    steps = []
    for k in held:
        s = obj.params.specs[k]
        _lo, hi = s.u_bounds()
        w = u.copy()
        w[k] += FD_STEP if u[k] + FD_STEP <= hi else -FD_STEP
        steps.append(w)
    obj.batch([u, *steps])
    r0 = obj.vector(u)
    jh = np.column_stack([(obj.vector(w) - r0) / (w[k] - u[k]) for k, w in zip(held, steps,
                                                                              strict=True)])
    b, *_ = np.linalg.lstsq(jac, jh, rcond=None)
    sh = np.full(len(held), CONSIDER_SIGMA) if sigmas is None else np.asarray(sigmas, dtype=float)
    contrib = (b * sh) ** 2  # n_free × n_held
    sig = np.sqrt(contrib.sum(axis=1))
    outcome.consider_cov = (b * sh) @ (b * sh).T
    z = float(scipy.stats.norm.ppf(0.5 + level / 2.0))
    names = [obj.params.specs[k].name for k in held]
    out: dict[str, dict[str, float]] = {}
    for j, i in enumerate(obj.free):
        spec = obj.params.specs[i]
        iv = outcome.intervals[j]
        out[spec.name] = {"sigma": float(sig[j]),
                          **{n: float(math.sqrt(contrib[j, c])) for c, n in enumerate(names)}}
        if not sig[j] > 0:
            continue
        lo_b, hi_b = spec.u_bounds()
        ends: list[float | None] = []
        for val in (iv.lower, iv.upper):
            if val is None:
                ends.append(None)
                continue
            t = spec.to_u(val)
            d = t - float(v_hat[j])
            t2 = float(v_hat[j]) + math.copysign(math.hypot(d, z * float(sig[j])), d)
            ends.append(spec.from_u(min(max(t2, lo_b), hi_b)))
        lo_e, hi_e = ends
        if lo_e is not None and hi_e is not None and lo_e > hi_e:
            lo_e, hi_e = hi_e, lo_e
        outcome.intervals[j] = ProfileInterval(
            iv.name, iv.estimate, lo_e, hi_e, iv.lower_kind, iv.upper_kind, iv.bounds, iv.wald,
            iv.quadratic, iv.extrapolated, iv.nfev, iv.points, iv.lower_point, iv.upper_point)
        what = (f"×/÷ {identify.factor95(z / identify.Z95 * float(sig[j])):.3g}"
                if spec.transform != "lin" else
                f"±{z * sig[j] * spec.scale:.3g}")
        note = f"widened by {what} (95 %) for the held {', '.join(names)}"
        outcome.notes[j] = f"{outcome.notes[j]}; {note}" if outcome.notes[j] else note
    return out


def _plain(obj: Objective, v: FloatArray) -> FloatArray:
    """The residual vector at free coordinates ``v`` without speculative Jacobian runs."""
    return obj.vector(obj.full(v))


def _wald(iv: ProfileInterval, spec: ParamSpec, cov: FloatArray, q: float, u: float, lo: float,
          hi: float, i: int) -> ProfileInterval:
    s = math.sqrt(cov[i, i]) if math.isfinite(cov[i, i]) else math.inf
    hw = math.sqrt(q) * s
    a_u, b_u = max(u - hw, lo), min(u + hw, hi)
    a, b = sorted((spec.from_u(a_u), spec.from_u(b_u)))
    lo_open, hi_open = a_u <= lo, b_u >= hi
    if spec.transform == "neglog":
        lo_open, hi_open = hi_open, lo_open
    return ProfileInterval(iv.name, spec.from_u(u), None if lo_open else a,
                           None if hi_open else b, "bound" if lo_open else "crossing",
                           "bound" if hi_open else "crossing", iv.bounds, iv.wald, True, False, 0,
                           [])


def _verify(obj: Objective, sur: Any, iv: ProfileInterval, i: int, v_hat: FloatArray,
            lb: FloatArray, ub: FloatArray, chi2_min: float, q: float,
            spec: ParamSpec) -> tuple[ProfileInterval, str]:
    """Check a surrogate interval's ends with true runs; move them by a secant where needed."""
    ends: dict[str, tuple[float | None, str]] = {}
    notes = []
    # ends in u of the free coordinate (the sides as in the u-space of the profile)
    for side, pt in (("lower", iv.lower_point), ("upper", iv.upper_point)):
        if pt is None:
            continue
        t = float(pt[i])
        p = np.asarray(pt, dtype=np.float64)
        d = math.nan
        for _ in range(3):
            obj.batch([obj.full(p)])
            r = _plain(obj, p)
            d = float(r @ r) - chi2_min
            if d > 0 and abs(math.sqrt(d) - math.sqrt(q)) <= VERIFY_TOLERANCE * math.sqrt(q):
                break
            scale = math.sqrt(q / d) if d > 0 else 2.0
            t_new = float(v_hat[i] + (t - v_hat[i]) * min(max(scale, 0.5), 2.0))
            t_new = min(max(t_new, float(lb[i])), float(ub[i]))
            if t_new == t:
                break
            t = t_new
            p = _surrogate_profile_at(sur, i, t, v_hat, lb, ub)
        ok = d > 0 and abs(math.sqrt(d) - math.sqrt(q)) <= VERIFY_TOLERANCE * math.sqrt(q)
        ends[side] = (spec.from_u(t), "verified" if ok else f"Δχ² = {d:.3g} there, not {q:.3g}")
        notes.append(f"{side} end {'confirmed' if ok else 'not confirmed'} by true runs"
                     + ("" if ok else f" (Δχ² = {d:.3g} there, threshold {q:.3g})"))
    lo = iv.lower if "lower" not in ends else ends["lower"][0]
    hi = iv.upper if "upper" not in ends else ends["upper"][0]
    if lo is not None and hi is not None and lo > hi:
        lo, hi = hi, lo
    new = ProfileInterval(iv.name, iv.estimate, lo, hi, iv.lower_kind, iv.upper_kind, iv.bounds,
                          iv.wald, iv.quadratic, iv.extrapolated, iv.nfev, iv.points,
                          iv.lower_point, iv.upper_point)
    return new, "; ".join(notes)


# =================================================================================================
# The fit
# =================================================================================================
def _least_squares(obj: Objective, v0: FloatArray, lb: FloatArray, ub: FloatArray,
                   max_nfev: int) -> scipy.optimize.OptimizeResult:
    v_start = np.clip(v0, lb + 1e-10 * (ub - lb), ub - 1e-10 * (ub - lb))
    try:
        return scipy.optimize.least_squares(
            obj.fun, v_start, jac=obj.jac, bounds=(lb, ub), method="trf", x_scale=STEP_SCALE,
            ftol=1e-3, xtol=1e-3, gtol=1e-6, max_nfev=max_nfev)
    except CalibrationError:
        raise
    except (ValueError, np.linalg.LinAlgError) as e:
        raise CalibrationError(f"the optimiser failed ({e}); try fewer `params` or other "
                               "`bounds`") from None


def _verdict(iv: ProfileInterval, spec: ParamSpec, value: float) -> tuple[str, str]:
    """The fitted parameter's verdict and why: identified, constrained or not identified."""
    if not iv.bounded:
        if "budget" in (iv.lower_kind, iv.upper_kind):
            return "not identified", "the interval search ran out of budget before an end"
        return "not identified", (f"the profile stays within the threshold up to a bound "
                                  f"({iv.text()})")
    assert iv.lower is not None and iv.upper is not None
    if spec.transform == "lin":
        half = max(iv.upper - value, value - iv.lower)
        ref = max(abs(value), 0.1 * (spec.hi - spec.lo))
        rel = half / ref
        what = f"±{half:.3g} ({100 * rel:.3g} %)"
    else:
        rel = math.exp(max(abs(math.log(iv.upper / value)), abs(math.log(iv.lower / value)))) - 1
        what = f"×/÷ {1 + rel:.3g}"
    if rel <= IDENTIFIED_WITHIN:
        return "identified", f"95 % within {what}"
    return "constrained", (f"95 % within {what}: bounded, but not to ±"
                           f"{100 * IDENTIFIED_WITHIN:g} %")


def fit_segments(
    model: Model,
    segments: Sequence[SegmentData],
    params: Parameters,
    *,
    weights: Mapping[str, float] | None = None,
    runner: Runner | None = None,
    max_evals: int = 100,
    interval_evals: int | None = None,
    step: float = FD_STEP,
    scan: int = 0,
    free_anyway: Sequence[str] = (),
    progress: Callable[[int], None] | None = None,
    level: float = LEVEL,
) -> SegmentFit:
    """Fit one parameter set to one or several prepared segments; the core of calibration.

    Parameters
    ----------
    model
        The calibration model.
    segments
        The segments fitted jointly (:func:`~trialkit.simulator.calibrate.features.segment_data`).
    params
        The parameter vector (:func:`param_specs`).
    weights
        Target → weight [–] (default 1 each).
    runner
        Where simulations run (default: one local process).
    max_evals
        Budget of simulator runs for the start scan and the optimiser (all segments counted).
    interval_evals
        Budget of simulator runs for the intervals (default :data:`INTERVAL_EVALS_PER_PARAMETER`
        per fitted parameter and segment).
    step
        Forward-difference step in fitting coordinates.
    scan
        Points of the scrambled-Sobol start scan (×/÷ 1.4 around the start); 0: none.
    free_anyway
        Keys fitted even when the identifiability analysis would hold them.
    progress
        Called with the number of simulations finished in each batch.
    level
        Confidence level of the intervals.

    Raises
    ------
    CalibrationError
        The start cannot be simulated, or the optimiser failed.
    """
    w = parse_weights(weights) if not isinstance(weights, dict) else {**parse_weights(None),
                                                                        **weights}
    own = runner is None
    runner = runner or Runner(workers=1)
    t_all = time.perf_counter()
    try:
        obj = Objective(model, params, segments, w, runner, step, progress)
        model.check(params.start)
        t_id = time.perf_counter()
        start = identify_start(obj, free_anyway)
        t_id = time.perf_counter() - t_id
        u0 = params.u_start()
        held = list(start.held)
        free = list(start.free)
        converged, message, iterations = True, "nothing to fit: every parameter is held", 0
        considered: dict[str, dict[str, float]] = {}
        t_fit = t_int = 0.0
        fitted: list[FittedParameter] = []
        outcome: IntervalOutcome | None = None
        chi2: Chi2 | None = None
        v = np.zeros(0)
        for attempt in range(len(params)):
            obj.free = free
            if not free:
                break
            t1 = time.perf_counter()
            v, converged, message, iterations = _fit(obj, free, max_evals, scan, attempt)
            t_fit += time.perf_counter() - t1
            if not converged:
                break
            t1 = time.perf_counter()
            jac = obj.jac(v)
            budget = (interval_evals if interval_evals is not None else
                      INTERVAL_EVALS_PER_PARAMETER * len(free) * len(segments))
            outcome = intervals(obj, v, jac, budget, level=level)
            if outcome.result.better_minimum is not None:
                # the profile found a lower χ²: the fit had not converged; fit from there, again
                bm = np.asarray(outcome.result.better_minimum)
                v = _polish(obj, free, bm, max_evals)
                jac = obj.jac(v)
                outcome = intervals(obj, v, jac, budget, level=level)
            v = outcome.v_hat
            held_idx = [i for i in range(len(params)) if i not in free]
            if held_idx:
                sig_h = {h.name: h.sigma_consider for h in held}
                considered = consider(obj, v, jac, held_idx, outcome, level=level,
                                      sigmas=[sig_h.get(params.specs[i].name, CONSIDER_SIGMA)
                                              for i in held_idx])
            t_int += time.perf_counter() - t1
            fitted, demote = _fitted(obj, free, v, outcome, jac, set(free_anyway))
            if not demote:
                break
            for i in demote:
                p = next(f for f in fitted if f.name == params.specs[i].name)
                sugg = [x.to_dict() for x in start.analysis[p.name].suggestions]
                held.append(HeldParameter(
                    p.name, params.specs[i].start, "not identified by the fit",
                    f"the fit gave {p.value:.4g}, 95 % {p.interval} ({p.reason}); held at its "
                    "configured value and the others fitted again", sugg, CONSIDER_SIGMA))
            free = [i for i in free if i not in demote]
            fitted = []
            outcome = None
        # constrained but not identified: not written as fitted (FITTED.toml keeps the configured
        # value); the identified ones keep the values and intervals of the fit in which these were
        # free, so their intervals already count these parameters' uncertainty
        for p in [f for f in fitted if f.verdict == "constrained"]:
            sp = params.specs[params.names.index(p.name)]
            sugg = [x.to_dict() for x in start.analysis[p.name].suggestions]
            off = sp.to_u(p.value) - sp.to_u(sp.start)
            sd = abs(sp.to_u(p.ci95[1]) - sp.to_u(p.ci95[0])) / (2 * identify.Z95)
            held.append(HeldParameter(
                p.name, sp.start, "constrained by the fit, not identified",
                f"the fit gave {p.value:.4g}, 95 % {p.interval} ({p.reason}); not written as "
                "fitted: FITTED.toml keeps its configured value", sugg, math.hypot(off, sd),
                p.value, p.ci95, p.interval))
        fitted = [f for f in fitted if f.verdict != "constrained"]
        if not free:
            considered = {}
        u_hat = obj.full(v) if free else u0
        cov_fit = None
        if free and outcome is not None:
            sc = outcome.result.scale_factor if outcome.result.scaled else 1.0
            cov_fit = identify.covariance(jac) * sc
            if outcome.consider_cov is not None:
                cov_fit = cov_fit + outcome.consider_cov
        r_fit = obj.residuals(u_hat)
        vec = r_fit.vector
        n_free = len(free) if free else 0
        dof = max(len(vec) - n_free, 1)
        chi2_total = float(vec @ vec)
        pr = outcome.result if outcome is not None else None
        chi2 = Chi2({k: (r_fit.chi2[k], r_fit.rows[k]) for k in r_fit.chi2
                     if obj.weights.get(k, 0) > 0},
                    chi2_total, len(vec), dof, float(scipy.stats.chi2.sf(chi2_total, dof)),
                    bool(pr.scaled) if pr else False, pr.scale_factor if pr else 1.0,
                    pr.scale_reason if pr else "no fit",
                    all(obj.weights[t] in (0.0, 1.0) for t in obj.weights))
        fits = []
        for k, seg in enumerate(segments):
            fits.append(misfit_of(seg.label, seg, obj_residuals_every(obj, u0, k),
                                  obj_residuals_every(obj, u_hat, k), obj.weights))
        joint = obj.values(u_hat)
        joint = {n: joint[n] for n in (params.names[i] for i in free)}
        values = {p.name: joint[p.name] for p in fitted}
        total = time.perf_counter() - t_all
        flat = [{"name": d.name(), "sigma_relative": d.sigma if math.isfinite(d.sigma) else None,
                 "sigma_log": d.sigma if math.isfinite(d.sigma) else None,
                 "components": d.components}
                for d in start.analysis.directions if not d.pinned]
        noise_detail = [] if obj.noise is None else [
            {"segment": seg.label, "targets": nz.detail} for seg, nz in zip(segments, obj.noise,
                                                                            strict=True)]
        return SegmentFit(
            values=values, parameters=fitted, held=held, flat_directions=flat, fit=fits[0],
            validation=[], converged=converged, message=message, evaluations=obj.runs,
            iterations=iterations, residual_sigma=math.sqrt(chi2_total / dof),
            timing={"total_s": total, "simulation_s": obj.sim_wall,
                    "simulation_compute_s": obj.sim_compute, "other_s": total - obj.sim_wall,
                    "identify_s": t_id, "fit_s": t_fit, "intervals_s": t_int},
            identifiability={**start.analysis.to_dict(), "runs": start.runs},
            identifiability_text=start.analysis.to_text(), chi2=chi2, fits=fits,
            profile=None if pr is None else pr.to_dict(), noise=noise_detail,
            considered=considered, covariance=cov_fit,
            free_specs=[params.specs[i] for i in free], v_hat=v if free else None,
            joint_values=joint)
    finally:
        if own:
            runner.close()


def obj_residuals_every(obj: Objective, u: FloatArray, k: int) -> Residuals:
    """Residuals of segment ``k`` alone at ``u``, every target weighted 1 (its own χ² per target).

    Parameters
    ----------
    obj
        The objective (SEs set).
    u
        Full coordinates.
    k
        The segment's position.
    """
    rows = obj.rows(u)
    if rows is None:
        return Residuals.penalty(0, PENALTY)
    return combine([rows[k]], {t: 1.0 for t in TARGETS})


def _fit(obj: Objective, free: list[int], max_evals: int, scan: int,
         attempt: int) -> tuple[FloatArray, bool, str, int]:
    """Scan, least squares with SEs fixed, SEs at the optimum, one more pass."""
    params = obj.params
    n = len(free)
    ns = len(obj.segments)
    specs = [params.specs[i] for i in free]
    lb = np.array([s.u_bounds()[0] for s in specs])
    ub = np.array([s.u_bounds()[1] for s in specs])
    v0 = np.zeros(n)
    u0 = obj.full(v0)
    obj.set_noise(u0)
    runs0 = obj.runs
    par = max(1, obj.runner.parallelism)
    obj.speculate = par > 1 and math.ceil((n + 1) * ns / par) == math.ceil(n * ns / par)
    r0 = obj.fun(v0)
    v_best = v0
    if scan > 0 and n > 0 and attempt == 0:
        with warnings.catch_warnings():  # a scan of 2n points is no power of 2: fine here
            warnings.simplefilter("ignore", UserWarning)
            pts = scipy.stats.qmc.Sobol(n, scramble=True, seed=0).random(scan)
        cand = [np.clip(v0 + SCAN_RADIUS * (2 * p - 1), lb, ub) for p in pts]
        obj.batch([obj.full(c) for c in cand])
        costs = [float(np.sum(_plain(obj, c) ** 2)) for c in cand]
        k = int(np.argmin(costs))
        if costs[k] < float(r0 @ r0):
            v_best = cand[k]
    per = (n + 1) * ns
    max_nfev = max(2, int((max_evals - (obj.runs - runs0)) // per))
    sol = _least_squares(obj, v_best, lb, ub, max_nfev)
    v = np.asarray(sol.x, dtype=np.float64)
    if float(np.sum(_plain(obj, v) ** 2)) > float(r0 @ r0):
        v = v0
    converged = bool(sol.status > 0)
    iterations = int(sol.nfev)
    message = str(sol.message)
    if sol.status >= 0:
        # the SEs at the optimum (coherence and simulated − measured series there), one more
        # pass; it also finishes a first pass the budget stopped short
        obj.set_noise(obj.full(v))
        left = max_evals - (obj.runs - runs0)
        sol2 = _least_squares(obj, v, lb, ub, max(2, int(left // per)))
        v2 = np.asarray(sol2.x, dtype=np.float64)
        moved = float(np.max(np.abs(v2 - v))) if len(v) else 0.0
        if float(np.sum(_plain(obj, v2) ** 2)) <= float(np.sum(_plain(obj, v) ** 2)):
            v = v2
        # converged: the second pass says so, or it stopped (budget) within 1 % of a converged
        # first pass (the new SEs moved the optimum by less than that)
        converged = bool(sol2.status > 0) or (converged and moved < 0.01)
        iterations += int(sol2.nfev)
        message = str(sol2.message)
    obj.speculate = False
    return v, converged, message, iterations


def _polish(obj: Objective, free: list[int], v0: FloatArray, max_evals: int) -> FloatArray:
    """One least-squares pass from ``v0`` (SEs there), the better of the two."""
    specs = [obj.params.specs[i] for i in free]
    lb = np.array([s.u_bounds()[0] for s in specs])
    ub = np.array([s.u_bounds()[1] for s in specs])
    obj.set_noise(obj.full(v0))
    sol = _least_squares(obj, v0, lb, ub, max(2, max_evals // ((len(free) + 1) *
                                                               len(obj.segments))))
    v = np.asarray(sol.x, dtype=np.float64)
    return v if float(np.sum(_plain(obj, v) ** 2)) <= float(np.sum(_plain(obj, v0) ** 2)) else v0


def _fitted(obj: Objective, free: list[int], v: FloatArray, outcome: IntervalOutcome,
            jac: FloatArray, anyway: set[str]) -> tuple[list[FittedParameter], list[int]]:
    params = obj.params
    pr = outcome.result
    cov = identify.covariance(jac) * (pr.scale_factor if pr.scaled else 1.0)
    out: list[FittedParameter] = []
    demote: list[int] = []
    for k, i in enumerate(free):
        sp = params.specs[i]
        iv = outcome.intervals[k]
        val = sp.from_u(float(v[k]))
        su = math.sqrt(cov[k, k]) if math.isfinite(cov[k, k]) and cov[k, k] >= 0 else math.inf
        sig = su * sp.scale if sp.transform == "lin" else (abs(val) * su if math.isfinite(su)
                                                            else math.inf)
        lo_b, hi_b = sp.u_bounds()
        at_bound = abs(float(v[k]) - lo_b) < 1e-6 or abs(float(v[k]) - hi_b) < 1e-6
        verdict, why = _verdict(iv, sp, val)
        note = outcome.notes[k]
        if note:
            why += f"; {note}"
        ci = (sp.lo if iv.lower is None else iv.lower, sp.hi if iv.upper is None else iv.upper)
        out.append(FittedParameter(sp.name, sp.start, val, sig, (min(ci), max(ci)), sp.lo, sp.hi,
                                   verdict == "identified", at_bound, iv.text(),
                                   outcome.methods[k], verdict, why))
        if verdict != "identified" and sp.name in anyway:
            out[-1].reason = why + "; fitted because it was named in `free_anyway`"
        elif verdict == "not identified":
            demote.append(i)
    return out, demote


def fit_segment(
    model: Model,
    seg: SegmentData,
    params: Parameters,
    **kwargs: Any,
) -> SegmentFit:
    """Fit the parameter vector to one prepared segment (:func:`fit_segments` with one).

    Parameters
    ----------
    model
        The calibration model.
    seg
        The segment.
    params
        The parameter vector.
    **kwargs
        As :func:`fit_segments`.
    """
    return fit_segments(model, [seg], params, **kwargs)


__all__ = [
    "CONSIDER_SIGMA",
    "DEFAULT_PARAMETERS",
    "FD_STEP",
    "IDENTIFIED_WITHIN",
    "IDENTIFY_STEP",
    "LEVEL",
    "PHYSICAL_BOUNDS",
    "Chi2",
    "FittedParameter",
    "HeldParameter",
    "IntervalOutcome",
    "Objective",
    "ParamSpec",
    "Parameters",
    "SegmentFit",
    "SegmentMisfit",
    "StartAnalysis",
    "check_free_anyway",
    "consider",
    "fit_segment",
    "fit_segments",
    "identify_start",
    "intervals",
    "misfit_of",
    "param_specs",
    "parse_bounds",
    "parse_weights",
]
