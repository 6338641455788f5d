"""Profile-likelihood intervals that cover, for every fitted parameter.

The misfit is χ²(u) = ‖r(u)‖², r the residuals each divided by its own standard error
(:mod:`.noise`) and u the fitting coordinates (ln θ for a positive parameter). For parameter i the
**profile** is χ²_p(t) = min over the others of χ²(u | u_i = t), re-optimised at every t (here by
:func:`scipy.optimize.least_squares`, trust-region reflective within the bounds, warm-started from
the nearest profile point already computed). By Wilks' theorem Δχ²_p(t) = χ²_p(t) − χ²_min is
asymptotically χ²₁ at the truth, so {t : Δχ²_p(t) < q}, q the χ²₁ quantile of the level (3.84 at 95 %),
is the interval. Unlike the covariance (Wald) interval û ± √q·σ it follows the misfit where it is
not quadratic, and it accounts for the other parameters because they are re-fitted.

Each side is found by stepping out from û (first step √q·σ_Wald, later steps extrapolating
Δχ² as quadratic, growing at most ×4 a step) until Δχ²_p ≥ q brackets the crossing, then regula
falsi (Illinois) on √Δχ²_p − √q, a straight line for a quadratic profile, to ±1 % in Δχ² or
``xtol`` in u. When the profile stays below q up to a bound, that side has no
limit within the bounds: the interval is one-sided (``≥ 0.8``, ``≤ 3.1``) or ``unbounded within
[lo, hi]``, never a tight interval along a flat direction.

**Poor fits.** When χ²_min is improbably large for ν = m_eff − n degrees of freedom (p < 0.05 under
χ²_ν, :data:`POOR_FIT_P`), the standard errors are too small or the model cannot reproduce the
data; either way unscaled intervals would be too narrow. ``scale="auto"`` then treats the excess as
noise (the Particle Data Group's scale factor): Δχ² is compared with s²·F₁,ν(level), s² = χ²_min/ν,
the profile-t interval with an estimated variance. It never shrinks intervals (s² < 1 is chance, or a
conservative noise model). Whether, why and by how much is in the result (``scaled``,
``scale_factor``, ``scale_reason``) and printed by ``to_text``.

**Is it quadratic?** Each interval is compared with the Wald interval from the covariance at û; when
either side's half-width differs by more than :data:`QUADRATIC_TOLERANCE` (30 %) of the profile's,
or a side is unbounded, ``quadratic`` is False: the covariance's σ does not describe that parameter
and only the profile interval should be quoted.

**Budget.** Every residual evaluation is counted (``nfev``); ``max_nfev`` stops the search (that
side is reported ``"budget"``). A simulator-backed residual costs a run per evaluation;
:func:`quadratic_surrogate` builds a cheap local model from 1 + 2n + n(n−1)/2 runs (the exact
quadratic through a design of steps) to profile instead, at the price of being an extrapolation
beyond its design radius (flagged). The default is the true profile.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import numpy.typing as npt
import scipy.optimize
import scipy.stats

from .identify import Batch, covariance, jacobian

FloatArray = npt.NDArray[np.float64]
Side = Literal["crossing", "bound", "budget"]
ScaleMode = Literal["auto", "never", "always"]

POOR_FIT_P = 0.05
"""``scale="auto"`` scales by the reduced χ² when P(χ²_ν ≥ χ²_min) is below this."""
QUADRATIC_TOLERANCE = 0.3
"""A profile side whose half-width differs from the Wald one by more than this fraction is not
quadratic."""
DEFAULT_XTOL = 2e-3
"""Crossings are located to this [u units; 0.2 % in a log parameter]."""
MAX_GROWTH = 4.0
"""A bracketing step grows at most by this factor."""
ROOT_FTOL = 0.005
"""A crossing is accepted when √Δχ² is within this fraction of √q (Δχ² within ±1 % of q)."""
UNBOUNDED_SPAN = 20.0
"""Without a finite bound a side is searched this far from û [u units; e^20 in a log parameter],
and reported ``"bound"`` (no limit) if the profile is still below the threshold there."""
WALD_STEP = 0.01
"""Central-difference step [u] of the Jacobian for the Wald covariance when none is given."""


class BudgetExhausted(Exception):
    """The residual-evaluation budget ran out (internal: ends a profile side)."""


class _Counted:
    """Residuals and their Jacobian with a shared evaluation counter and budget."""

    def __init__(self, fun: Callable[[FloatArray], FloatArray],
                 jac: Callable[[FloatArray], FloatArray] | None, budget: int | None,
                 jac_columns: Callable[[FloatArray, list[int]], FloatArray] | None = None) -> None:
        self.fun, self.jac_fun, self.budget, self.jac_cols = fun, jac, budget, jac_columns
        self.nfev = 0
        self.njev = 0

    def _spend(self, k: int) -> None:
        if self.budget is not None and self.nfev + k > self.budget:
            raise BudgetExhausted
        self.nfev += k

    def r(self, u: FloatArray) -> FloatArray:
        self._spend(1)
        return np.asarray(self.fun(u), dtype=np.float64)

    @property
    def has_jac(self) -> bool:
        return self.jac_fun is not None or self.jac_cols is not None

    def j(self, u: FloatArray, cols: list[int] | None = None) -> FloatArray:
        self.njev += 1
        if self.jac_cols is not None:
            return np.asarray(self.jac_cols(u, list(range(len(u))) if cols is None else cols),
                              dtype=np.float64)
        assert self.jac_fun is not None
        full = np.asarray(self.jac_fun(u), dtype=np.float64)
        return full if cols is None else full[:, cols]


@dataclass(frozen=True)
class ProfileInterval:
    """The profile-likelihood interval of one parameter.

    Attributes
    ----------
    name
        Parameter.
    estimate
        Best-fit value [parameter units].
    lower, upper
        Interval ends [parameter units]; ``None`` where the profile stays below the threshold up to
        the bound (no limit within the bounds) or the budget ran out first.
    lower_kind, upper_kind
        ``"crossing"`` (found), ``"bound"`` (none within the bounds) or ``"budget"``.
    bounds
        The parameter's bounds [parameter units].
    wald
        The covariance interval, clipped to the bounds [parameter units].
    quadratic
        The profile and Wald intervals agree within :data:`QUADRATIC_TOLERANCE` on both sides.
    extrapolated
        A side lies beyond the surrogate's trust radius (only with ``trust_radius``).
    nfev
        Residual evaluations spent on this parameter.
    points
        The profile as computed: (u, Δχ²) pairs in fitting coordinates.
    lower_point, upper_point
        The full coordinate vector u at each found end (the profiled coordinate at the crossing,
        the others at the nearest computed profile optimum), ``None`` where no end was found; what
        a caller verifies a surrogate's crossing with.
    """

    name: str
    estimate: float
    lower: float | None
    upper: float | None
    lower_kind: Side
    upper_kind: Side
    bounds: tuple[float, float]
    wald: tuple[float, float]
    quadratic: bool
    extrapolated: bool
    nfev: int
    points: list[tuple[float, float]] = field(repr=False)
    lower_point: FloatArray | None = field(default=None, repr=False)
    upper_point: FloatArray | None = field(default=None, repr=False)

    def text(self, fmt: str = ".4g") -> str:
        """``"[a, b]"``, ``"≥ a"``, ``"≤ b"`` or ``"unbounded within [lo, hi]"`` (``?``: budget)."""
        lo, hi = self.bounds
        if self.lower_kind == "bound" and self.upper_kind == "bound":
            if not (math.isfinite(lo) or math.isfinite(hi)):
                return "unbounded"
            return f"unbounded within [{lo:{fmt}}, {hi:{fmt}}]"
        a = "?" if self.lower is None else f"{self.lower:{fmt}}"
        b = "?" if self.upper is None else f"{self.upper:{fmt}}"
        if self.lower_kind == "bound":
            return f"≤ {b}"
        if self.upper_kind == "bound":
            return f"≥ {a}"
        return f"[{a}, {b}]"

    @property
    def bounded(self) -> bool:
        """Both ends found."""
        return self.lower_kind == "crossing" and self.upper_kind == "crossing"

    def covers(self, value: float) -> bool:
        """``value`` lies inside (an open side extends to its bound)."""
        lo = self.bounds[0] if self.lower is None else self.lower
        hi = self.bounds[1] if self.upper is None else self.upper
        return lo <= value <= hi

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"name": self.name, "estimate": self.estimate, "lower": self.lower,
                "upper": self.upper, "lower_kind": self.lower_kind, "upper_kind": self.upper_kind,
                "text": self.text(), "bounds": list(self.bounds), "wald": list(self.wald),
                "quadratic": self.quadratic, "extrapolated": self.extrapolated, "nfev": self.nfev}


@dataclass
class ProfileResult:
    """Profile intervals of a fit and how they were computed.

    Attributes
    ----------
    intervals
        One per profiled parameter.
    level
        Confidence level [–].
    threshold
        The Δχ² that bounds the interval (χ²₁ quantile, or s²·F₁,ν quantile when scaled).
    chi2_min, dof
        χ² at the best fit and its degrees of freedom ν = m_eff − n.
    p_value
        P(χ²_ν ≥ χ²_min) [–].
    scaled, scale_factor, scale_reason
        Whether Δχ² was compared against a threshold scaled by s² = χ²_min/ν, s², and why.
    nfev
        Residual evaluations in total (including the Wald Jacobian when computed here).
    better_minimum
        u of a lower χ² found while profiling (the fit had not converged), else ``None``; every
        parameter was then re-fitted from there and the intervals recomputed from that optimum
        (once; ``nfev`` counts both passes).
    surrogate
        The residuals profiled were a surrogate model.
    """

    intervals: list[ProfileInterval]
    level: float
    threshold: float
    chi2_min: float
    dof: int
    p_value: float
    scaled: bool
    scale_factor: float
    scale_reason: str
    nfev: int
    better_minimum: FloatArray | None = None
    surrogate: bool = False

    def __getitem__(self, name: str) -> ProfileInterval:
        for p in self.intervals:
            if p.name == name:
                return p
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"intervals": [p.to_dict() for p in self.intervals], "level": self.level,
                "threshold_delta_chi2": self.threshold, "chi2_min": self.chi2_min, "dof": self.dof,
                "p_value": self.p_value, "scaled": self.scaled, "scale_factor": self.scale_factor,
                "scale_reason": self.scale_reason, "nfev": self.nfev,
                "better_minimum": None if self.better_minimum is None else
                self.better_minimum.tolist(), "surrogate": self.surrogate}

    def to_text(self) -> str:
        """The intervals, one a line, with the χ² and any scaling stated."""
        pct = f"{100 * self.level:g} %"
        lines = [f"χ² = {self.chi2_min:.4g} for ν = {self.dof} (p = {self.p_value:.3g}); "
                 f"{pct} intervals at Δχ² = {self.threshold:.4g}"
                 + (f", scaled by s² = {self.scale_factor:.3g} ({self.scale_reason})"
                    if self.scaled else f" ({self.scale_reason})")
                 + ("; profiled on a local surrogate" if self.surrogate else "")]
        for p in self.intervals:
            if "budget" in (p.lower_kind, p.upper_kind):
                note = ["budget exhausted before this end was found"]
            else:
                note = [] if p.quadratic else ["not quadratic: quote this interval, not ±σ"]
            if p.extrapolated:
                note.append("beyond the surrogate's design")
            lines.append(f"{p.name} = {p.estimate:.4g}, {pct}: {p.text()}"
                         + (f"  ({'; '.join(note)})" if note else ""))
        return "\n".join(lines)


def _identity(u: float) -> float:
    return u


def _value(g: Callable[[float], float], u: float) -> float:
    """g(u), with ±inf where g overflows (an unbounded coordinate)."""
    try:
        return g(u)
    except OverflowError:
        return math.inf if u > 0 else -math.inf


@dataclass
class _Best:
    """The lowest χ² seen while profiling, and where."""

    chi2: float
    u: FloatArray | None = None


def profile_intervals(
    residuals: Callable[[FloatArray], FloatArray],
    u_hat: npt.ArrayLike,
    lower: npt.ArrayLike,
    upper: npt.ArrayLike,
    *,
    names: Sequence[str] | None = None,
    from_u: Sequence[Callable[[float], float]] | None = None,
    level: float = 0.95,
    jac: Callable[[FloatArray], FloatArray] | None = None,
    jac_columns: Callable[[FloatArray, list[int]], FloatArray] | None = None,
    cov: npt.ArrayLike | None = None,
    dof: float | None = None,
    scale: ScaleMode = "auto",
    which: Sequence[int] | None = None,
    max_nfev: int | None = None,
    xtol: float = DEFAULT_XTOL,
    trust_radius: npt.ArrayLike | None = None,
    surrogate: bool = False,
    inner_options: Mapping[str, Any] | None = None,
    restart: bool = True,
    root_tol: float = ROOT_FTOL,
    _restarted: bool = False,
) -> ProfileResult:
    """Profile-likelihood intervals of every (or the ``which``) fitted parameter.

    Parameters
    ----------
    residuals
        r(u): residuals each divided by its own standard error [–], χ² = ‖r‖²; u in fitting
        coordinates (ln θ for a positive parameter).
    u_hat
        The best fit (n,) [u units].
    lower, upper
        Bounds of u (n,) [u units]; finite bounds make a flat direction end in "unbounded within".
    names
        Parameter names (default ``p0``, ``p1``, …).
    from_u
        Per parameter, u → value [parameter units] for the report (default identity; ``math.exp``
        for a log parameter). A decreasing map (a negative parameter) is handled.
    level
        Confidence level (0.95: Δχ² = 3.84).
    jac
        ∂r/∂u (m × n) for the inner optimiser (default: its own 2-point differences) and the Wald
        covariance. Its cost is not in ``nfev`` (a simulator-backed one counts its own runs).
    jac_columns
        ∂r/∂u restricted to the given columns, ``jac_columns(u, [j, …])`` (m × len): preferred
        over ``jac`` when given, so the inner fits of a simulator-backed Jacobian spend no runs
        on the profiled (fixed) coordinate.
    cov
        Covariance of u for the Wald comparison and the first bracketing step [u units²], unscaled
        ((JᵀJ)⁻¹); default from ``jac`` at û, or central differences (step :data:`WALD_STEP`).
    dof
        Effective number of independent residuals m_eff (default m); ν = m_eff − n.
    scale
        ``"auto"``: scale by s² = χ²_min/ν when the fit is poor (p < :data:`POOR_FIT_P`) and s² > 1;
        ``"never"``; ``"always"`` (as ``curve_fit`` with relative sigma, also shrinking).
    which
        Indices of the parameters to profile (default all).
    max_nfev
        Budget of residual evaluations for the whole call (``None``: unlimited).
    xtol
        Tolerance of each crossing [u units].
    trust_radius
        Per parameter [u units] (scalar or (n,)): sides beyond it are flagged ``extrapolated``
        (for a surrogate, its design radius).
    surrogate
        Record that ``residuals`` is a surrogate model.
    inner_options
        Extra keyword arguments of :func:`scipy.optimize.least_squares` for the inner fits
        (default ``ftol = xtol = gtol = 1e-8``). Each inner fit starts from the nearest profile
        point computed, its nuisances moved along the covariance's regression on the profiled
        coordinate (cov[j, i]/cov[i, i] per unit of it), which for a near-quadratic misfit is
        already the nuisance optimum.
    restart
        When a lower minimum turns up while profiling, re-fit from it and profile again (once);
        ``False``: only report it in ``better_minimum``.
    root_tol
        A crossing is accepted when √Δχ² is within this fraction of √q (default
        :data:`ROOT_FTOL`, Δχ² within ±1 %); any profile point, the bracketing ones included,
        that lands there ends its side.

    Returns
    -------
    ProfileResult
        Intervals, threshold, χ², scaling and the evaluation count.

    Raises
    ------
    ValueError
        Inconsistent shapes, û outside the bounds, a level outside (0, 1).
    """
    u0 = np.asarray(u_hat, dtype=np.float64).copy()
    n = len(u0)
    lb = np.broadcast_to(np.asarray(lower, dtype=np.float64), (n,)).copy()
    ub = np.broadcast_to(np.asarray(upper, dtype=np.float64), (n,)).copy()
    if not 0.0 < level < 1.0:
        raise ValueError(f"level must be in (0, 1), got {level}")
    if scale not in ("auto", "never", "always"):
        raise ValueError(f"scale {scale!r}: expected 'auto', 'never' or 'always'")
    if np.any(u0 < lb) or np.any(u0 > ub):
        raise ValueError("the best fit lies outside the bounds")
    if max_nfev is not None and max_nfev < 1:
        raise ValueError(f"max_nfev must be ≥ 1 (the best fit's residuals), got {max_nfev}")
    nm = [f"p{i}" for i in range(n)] if names is None else [str(x) for x in names]
    fu = list(from_u) if from_u is not None else [_identity] * n
    if len(nm) != n or len(fu) != n:
        raise ValueError(f"{len(nm)} names and {len(fu)} maps for {n} parameters")
    idx = list(range(n)) if which is None else [int(i) for i in which]
    rad = None if trust_radius is None else np.broadcast_to(
        np.asarray(trust_radius, dtype=np.float64), (n,))
    cnt = _Counted(residuals, jac, max_nfev, jac_columns)
    r_hat = cnt.r(u0)
    chi2_min = float(r_hat @ r_hat)
    m_eff = float(len(r_hat) if dof is None else dof)
    nu = max(round(m_eff) - n, 1)
    p_value = float(scipy.stats.chi2.sf(chi2_min, nu))
    s2 = chi2_min / nu
    q_chi2 = float(scipy.stats.chi2.ppf(level, 1))
    if scale == "always" or (scale == "auto" and p_value < POOR_FIT_P and s2 > 1.0):
        scaled = True
        q = s2 * float(scipy.stats.f.ppf(level, 1, nu))
        reason = ("always requested" if scale == "always" else
                  f"the fit is poor: χ²/ν = {s2:.3g}, p = {p_value:.2g} < {POOR_FIT_P:g}; the "
                  "excess scatter is treated as noise (standard errors too small or model error)")
    else:
        scaled = False
        q = q_chi2
        reason = ("scaling off" if scale == "never" else
                  f"χ²/ν = {s2:.3g} is consistent with the noise model (p = {p_value:.2g}): "
                  "not scaled")
    if cov is not None:
        c = np.asarray(cov, dtype=np.float64)
    elif cnt.has_jac:
        c = covariance(cnt.j(u0))
    else:
        try:
            c = covariance(jacobian(None, u0, step=WALD_STEP, lower=lb, upper=ub,
                                    batch=lambda pts: [cnt.r(p) for p in pts]).jac)
        except BudgetExhausted:  # no Wald comparison: every side is then searched from scratch
            c = np.diag(np.full(n, np.inf))
    sig_w = np.sqrt(np.clip(np.diag(c), 0.0, np.inf))

    opts: dict[str, Any] = {"ftol": 1e-8, "xtol": 1e-8, "gtol": 1e-8}
    opts.update(inner_options or {})
    best = _Best(chi2_min)

    def profile_at(i: int, t: float, start: FloatArray) -> tuple[float, FloatArray]:
        """χ²_p(t) and the nuisance optimum (full u)."""
        free = [k for k in range(n) if k != i]
        full = start.copy()
        if math.isfinite(c[i, i]) and c[i, i] > 0:
            beta = c[free, i] / c[i, i]
            if np.all(np.isfinite(beta)):
                full[free] = full[free] + beta * (t - start[i])
        full[i] = t
        if not free:
            r = cnt.r(full)
            return float(r @ r), full

        def f(v: FloatArray) -> FloatArray:
            w = full.copy()
            w[free] = v
            return cnt.r(w)

        def jf(v: FloatArray) -> FloatArray:
            w = full.copy()
            w[free] = v
            return cnt.j(w, free)

        x0 = np.clip(full[free], lb[free], ub[free])
        span = ub[free] - lb[free]
        eps = np.where(np.isfinite(span), 1e-10 * span, 0.0)
        x0 = np.clip(x0, lb[free] + eps, ub[free] - eps)
        sol = scipy.optimize.least_squares(f, x0, jac=jf if cnt.has_jac else "2-point",
                                           bounds=(lb[free], ub[free]),
                                           method="trf", **opts)
        full[free] = sol.x
        chi = float(2.0 * sol.cost)
        if chi < best.chi2 - 1e-6 * max(1.0, best.chi2) - 1e-3 * q:
            best.chi2, best.u = chi, full.copy()
        return chi, full

    intervals: list[ProfileInterval] = []
    for i in idx:
        n0 = cnt.nfev
        pts: dict[float, tuple[float, FloatArray]] = {float(u0[i]): (0.0, u0.copy())}
        sides: dict[int, tuple[float | None, Side]] = {}
        for sgn in (-1, 1):
            bound = float(lb[i] if sgn < 0 else ub[i])
            try:
                sides[sgn] = _side(i, sgn, u0, bound, sig_w[i], q, xtol, chi2_min, pts, profile_at,
                                   root_tol)
            except BudgetExhausted:
                sides[sgn] = (None, "budget")
        lo_u, lo_k = sides[-1]
        hi_u, hi_k = sides[1]
        # Wald interval in u, clipped
        hw = math.sqrt(q) * sig_w[i] if math.isfinite(sig_w[i]) else math.inf
        w_lo, w_hi = max(u0[i] - hw, lb[i]), min(u0[i] + hw, ub[i])
        quad = (lo_k == "crossing" and hi_k == "crossing" and math.isfinite(hw) and hw > 0
                and lo_u is not None and hi_u is not None
                and abs((u0[i] - lo_u) - hw) <= QUADRATIC_TOLERANCE * (u0[i] - lo_u)
                and abs((hi_u - u0[i]) - hw) <= QUADRATIC_TOLERANCE * (hi_u - u0[i]))
        extrap = False
        if rad is not None:
            extrap = any(x is not None and abs(x - u0[i]) > rad[i] for x in (lo_u, hi_u)) or (
                lo_k == "bound" and u0[i] - lb[i] > rad[i]) or (hi_k == "bound" and ub[i] - u0[i] > rad[i])
        g = fu[i]
        ends = [(None if lo_u is None else g(lo_u), lo_k), (None if hi_u is None else g(hi_u), hi_k)]
        end_pts: list[FloatArray | None] = []
        for t_end in (lo_u, hi_u):
            if t_end is None:
                end_pts.append(None)
                continue
            near = min(pts, key=lambda s: abs(s - t_end))
            full_end = pts[near][1].copy()
            full_end[i] = t_end
            end_pts.append(full_end)
        b_lo, b_hi = _value(g, float(lb[i])), _value(g, float(ub[i]))
        wl, wh = _value(g, float(w_lo)), _value(g, float(w_hi))
        if b_lo > b_hi:  # a decreasing map (a negative parameter): the sides swap
            ends.reverse()
            end_pts.reverse()
            b_lo, b_hi, wl, wh = b_hi, b_lo, wh, wl
        intervals.append(ProfileInterval(
            nm[i], g(float(u0[i])), ends[0][0], ends[1][0], ends[0][1], ends[1][1], (b_lo, b_hi),
            (wl, wh), bool(quad), bool(extrap), cnt.nfev - n0,
            sorted((t, v[0]) for t, v in pts.items()), end_pts[0], end_pts[1]))
    result = ProfileResult(intervals, level, q, chi2_min, nu, p_value, scaled,
                           s2 if scaled else 1.0, reason, cnt.nfev, None, surrogate)
    if best.u is not None:
        if restart and not _restarted:
            # the fit had not converged: re-fit every parameter from the better point, start again
            try:
                span = ub - lb
                eps = np.where(np.isfinite(span), 1e-10 * span, 0.0)
                sol = scipy.optimize.least_squares(
                    cnt.r, np.clip(best.u, lb + eps, ub - eps), jac=cnt.j if cnt.has_jac else
                    "2-point", bounds=(lb, ub), method="trf", **opts)
                bu = np.asarray(sol.x, dtype=np.float64)
                remaining = None if max_nfev is None else max(max_nfev - cnt.nfev, 0)
                again = profile_intervals(
                    residuals, bu, lb, ub, names=names, from_u=from_u, level=level, jac=jac,
                    jac_columns=jac_columns, cov=None, dof=dof, scale=scale, which=which,
                    max_nfev=remaining, xtol=xtol, trust_radius=trust_radius, surrogate=surrogate,
                    inner_options=inner_options, root_tol=root_tol, _restarted=True)
            except BudgetExhausted:
                result.better_minimum = best.u
                return result
            again.nfev += cnt.nfev
            again.better_minimum = bu
            return again
        result.better_minimum = best.u
    return result


def _side(
    i: int, sgn: int, u0: FloatArray, bound: float, sig: float, q: float, xtol: float,
    chi2_min: float, pts: dict[float, tuple[float, FloatArray]],
    profile_at: Callable[[int, float, FloatArray], tuple[float, FloatArray]],
    root_tol: float = ROOT_FTOL,
) -> tuple[float | None, Side]:
    """One side of one parameter's interval: (the crossing in u or None, its kind)."""
    room = min(abs(bound - u0[i]), UNBOUNDED_SPAN)
    if room == 0.0:
        return None, "bound"
    if math.isfinite(sig) and sig > 0:
        d = math.sqrt(q) * sig
    else:
        d = 0.25 * room
    d = min(d, room)

    def delta(t: float) -> float:
        if t in pts:
            return pts[t][0]
        near = min(pts, key=lambda s: abs(s - t))
        chi, full = profile_at(i, t, pts[near][1])
        pts[t] = (chi - chi2_min, full)
        return chi - chi2_min

    prev, dprev = float(u0[i]), 0.0
    sq = math.sqrt(q)
    while True:
        t = float(u0[i] + sgn * d)
        dv = delta(t)
        if abs(math.sqrt(max(dv, 0.0)) - sq) < root_tol * sq:
            return t, "crossing"
        if dv >= q:
            break
        if d >= room:
            return None, "bound"
        prev, dprev = t, dv
        # a quadratic profile crosses at d·√(q/Δχ²): aim a hair beyond it, so that the next
        # point either lands within the tolerance or brackets the crossing
        grow = math.sqrt(q / dv) * (1.0 + root_tol) if dv > 0 else MAX_GROWTH
        d = min(d * min(max(grow, 1.05), MAX_GROWTH), room)
    return _crossing(delta, prev, dprev, t, dv, q, xtol, root_tol), "crossing"


def _crossing(delta: Callable[[float], float], a: float, da: float, b: float, db: float, q: float,
              xtol: float, root_tol: float = ROOT_FTOL) -> float:
    """Where Δχ²_p = q between a (below) and b (above) [u units].

    The Illinois variant of regula falsi on the signed root g = √Δχ² − √q, a straight line for a
    quadratic profile (one step then); stops when |g| < :data:`ROOT_FTOL`·√q (Δχ² within ±1 % of q)
    or the bracket is within ``xtol``.
    """
    sq = math.sqrt(q)
    ga, gb = math.sqrt(max(da, 0.0)) - sq, math.sqrt(max(db, 0.0)) - sq
    side = 0
    for _ in range(60):
        if abs(b - a) <= xtol:
            break
        c = b - gb * (b - a) / (gb - ga)
        gc = math.sqrt(max(delta(c), 0.0)) - sq
        if abs(gc) < root_tol * sq:
            return c
        if (gc < 0) == (ga < 0):
            a, ga = c, gc
            if side == -1:
                gb *= 0.5
            side = -1
        else:
            b, gb = c, gc
            if side == 1:
                ga *= 0.5
            side = 1
    return b - gb * (b - a) / (gb - ga)


# =================================================================================================
# A cheap local model
# =================================================================================================
@dataclass
class QuadraticSurrogate:
    """The exact quadratic through a design of residual evaluations around a point.

    r(u) ≈ r₀ + G·δ + ½·δᵀH_kδ per residual k, δ = u − u₀, from 1 + 2n + n(n−1)/2 evaluations.

    Attributes
    ----------
    center
        u₀ [u units].
    r0
        r(u₀) (m,).
    grad
        G (m × n).
    hess
        H (m × n × n).
    step
        Design steps h (n,) [u units]: the model is an interpolation within them and an
        extrapolation beyond.
    nfev
        Evaluations the design cost.
    """

    center: FloatArray
    r0: FloatArray
    grad: FloatArray
    hess: FloatArray
    step: FloatArray
    nfev: int

    def __call__(self, u: npt.ArrayLike) -> FloatArray:
        """Model residuals at ``u``."""
        d = np.asarray(u, dtype=np.float64) - self.center
        return np.asarray(self.r0 + self.grad @ d + 0.5 * np.einsum("kij,i,j->k", self.hess, d, d),
                          dtype=np.float64)

    def jac(self, u: npt.ArrayLike) -> FloatArray:
        """Model Jacobian at ``u`` (m × n)."""
        d = np.asarray(u, dtype=np.float64) - self.center
        return np.asarray(self.grad + np.einsum("kij,j->ki", self.hess, d), dtype=np.float64)


def quadratic_surrogate(
    residuals: Callable[[FloatArray], FloatArray] | None,
    u0: npt.ArrayLike,
    step: float | npt.ArrayLike,
    *,
    lower: npt.ArrayLike | None = None,
    upper: npt.ArrayLike | None = None,
    batch: Batch | None = None,
) -> QuadraticSurrogate:
    """Build a :class:`QuadraticSurrogate` of the residuals around ``u0``.

    Parameters
    ----------
    residuals
        r(u) [–] (may be ``None`` when ``batch`` is given).
    u0
        The centre (the best fit) [u units].
    step
        Design step h per coordinate [u units] (scalar or (n,)); about the Wald half-width √q·σ,
        so the design spans the interval it is asked about.
    lower, upper
        Bounds of u: a coordinate with no room for +h is designed at −h, −2h instead.
    batch
        Evaluates a list of points at once (simulator runs in parallel), in order.

    Returns
    -------
    QuadraticSurrogate
        Exact for a quadratic r; for anything else the interpolating quadratic of the design
        (axis points u₀ + a·h_i·e_i, a ∈ {1, −1} or {−1, −2}, and one corner per pair).
    """
    x = np.asarray(u0, dtype=np.float64)
    n = len(x)
    h = np.broadcast_to(np.asarray(step, dtype=np.float64), (n,)).copy()
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=np.float64)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=np.float64)
    if batch is None:
        if residuals is None:
            raise ValueError("give residuals or batch")
        fun = residuals

        def run(points: Sequence[FloatArray]) -> Sequence[FloatArray]:
            return [np.asarray(fun(p), dtype=np.float64) for p in points]

        batch = run
    offs = []
    for i in range(n):
        if x[i] + h[i] <= hi[i] and x[i] - h[i] >= lo[i]:
            offs.append((1.0, -1.0))
        elif x[i] - 2 * h[i] >= lo[i]:
            offs.append((-1.0, -2.0))
        elif x[i] + 2 * h[i] <= hi[i]:
            offs.append((1.0, 2.0))
        else:
            raise ValueError(f"coordinate {i}: bounds narrower than two design steps of {h[i]:g}")
    points = [x.copy()]
    for i in range(n):
        for a in offs[i]:
            p = x.copy()
            p[i] += a * h[i]
            points.append(p)
    pairs = [(i, j) for i in range(n) for j in range(i + 1, n)]
    for i, j in pairs:
        p = x.copy()
        p[i] += offs[i][0] * h[i]
        p[j] += offs[j][0] * h[j]
        points.append(p)
    res = [np.asarray(r, dtype=np.float64) for r in batch(points)]
    r0 = res[0]
    m = len(r0)
    grad = np.zeros((m, n))
    hess = np.zeros((m, n, n))
    for i in range(n):
        a, b = offs[i][0] * h[i], offs[i][1] * h[i]
        ra, rb = res[1 + 2 * i] - r0, res[2 + 2 * i] - r0
        # r(δ) − r0 = g·δ + ½c·δ² through δ = a and δ = b
        det = a * b * (b - a) / 2.0
        grad[:, i] = (ra * b * b / 2.0 - rb * a * a / 2.0) / det
        hess[:, i, i] = (rb * a - ra * b) / det
    for k, (i, j) in enumerate(pairs):
        di, dj = offs[i][0] * h[i], offs[j][0] * h[j]
        rc = res[1 + 2 * n + k] - r0
        cross = (rc - grad[:, i] * di - grad[:, j] * dj - 0.5 * hess[:, i, i] * di * di
                 - 0.5 * hess[:, j, j] * dj * dj) / (di * dj)
        hess[:, i, j] = hess[:, j, i] = cross
    return QuadraticSurrogate(x.copy(), r0, grad, hess, h, len(points))


__all__ = [
    "DEFAULT_XTOL",
    "POOR_FIT_P",
    "QUADRATIC_TOLERANCE",
    "ProfileInterval",
    "ProfileResult",
    "QuadraticSurrogate",
    "profile_intervals",
    "quadratic_surrogate",
]
