"""Identifiability before runs are spent: what the chosen targets can and cannot pin down.

Input: the sensitivity matrix J (m residuals × n parameters) of the residuals with respect to the
fitting coordinates u (ln θ for a positive parameter, ln|θ| for a negative one), every residual
divided by its own standard error (:mod:`.noise`), so J is dimensionless and JᵀJ is the Fisher
information of u. The rows must be independent unit-variance residuals (band means with
:func:`.noise.band_log_psd_sd` ``between_bands=True``, not raw correlated PSD bins).

From it, in the linear (Gauss–Newton) approximation around the point where J was taken:

- **marginal** σ_i = √((JᵀJ)⁻¹)_ii: the 1σ of u_i when every other parameter is fitted too;
- **conditional** σ_i = 1/√(JᵀJ)_ii: the 1σ if every other parameter were known exactly;
- the **SVD** J = U·S·Vᵀ: direction v_k is known to σ = 1/s_k, and is named as the product of the
  parameters raised to its components, scaled so the largest is 1
  (``a × b^-0.9`` is the direction (1, −0.9)/‖·‖ in log space);
- a **verdict** per parameter (:data:`SIGMA_IDENTIFIED` is the threshold):

  ``identified``
      marginal σ ≤ threshold;
  ``only in combination``
      conditional σ ≤ threshold < marginal σ: the data pin a product with other parameters (the
      pinned directions it is part of are listed), not the parameter alone;
  ``not identified``
      conditional σ > threshold: even with every other parameter known, the targets barely respond.

  each with the targets that carry its information (their share of (JᵀJ)_ii) and, given the
  sensitivities of candidate targets not in the fit, which of them would identify it.

The default threshold σ_log = ln 2 / 1.96 ≈ 0.354 says "a 95 % interval within a factor 2 either
way": a parameter known worse than that is no calibration of it. For a parameter fitted in linear
coordinates (one whose range spans 0) the threshold is in its own coordinate units; pass it in
``thresholds``.

:func:`jacobian` builds J by central differences in the fitting coordinates (:func:`jacobian_log`:
directly in ln|θ|), its evaluations batched so a simulator can run them in parallel.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]
Verdict = Literal["identified", "only in combination", "not identified"]

Z95 = 1.959963984540054
"""Two-sided 95 % normal quantile."""
SIGMA_IDENTIFIED = math.log(2.0) / Z95
"""Largest marginal σ in log space for "identified": the 95 % interval within ×/÷ 2 (≈ 0.354)."""
COMPONENT_MIN = 0.2
"""A parameter is part of a direction (and its name) when its component in the unit vector is at
least this large."""
NULL_RTOL = 1e-10
"""Singular values below this fraction of the largest are exactly null (σ = ∞ along them)."""
DEFAULT_STEP = 0.05
"""Central-difference step in fitting coordinates (ln θ: a ±5 % change)."""


def factor95(sigma: float) -> float:
    """The 95 % interval ×/÷ factor exp(1.96·σ) of a log-space 1σ [–]; ``inf`` when it overflows.

    Parameters
    ----------
    sigma
        1σ in log units (``inf`` allowed).
    """
    x = Z95 * sigma
    return math.exp(x) if math.isfinite(x) and x < 700.0 else math.inf


# =================================================================================================
# Finite-difference sensitivities
# =================================================================================================
class JacobianEstimate(NamedTuple):
    """A finite-difference Jacobian.

    Attributes
    ----------
    jac
        ∂r/∂u (m × n) [residual units per coordinate unit].
    center
        r(u) at the point (m,), or ``None`` when no one-sided difference needed it.
    nfev
        Residual evaluations spent.
    one_sided
        Indices of the coordinates differenced one-sided (within a step of a bound).
    """

    jac: FloatArray
    center: FloatArray | None
    nfev: int
    one_sided: list[int]


Batch = Callable[[Sequence[FloatArray]], Sequence[FloatArray]]


def _serial(fun: Callable[[FloatArray], FloatArray]) -> Batch:
    def run(points: Sequence[FloatArray]) -> list[FloatArray]:
        return [np.asarray(fun(p), dtype=np.float64) for p in points]

    return run


def jacobian(
    fun: Callable[[FloatArray], FloatArray] | None,
    u: npt.ArrayLike,
    *,
    step: float | npt.ArrayLike = DEFAULT_STEP,
    lower: npt.ArrayLike | None = None,
    upper: npt.ArrayLike | None = None,
    batch: Batch | None = None,
) -> JacobianEstimate:
    """Central-difference Jacobian of a residual vector in fitting coordinates.

    Parameters
    ----------
    fun
        r(u): residuals [SE units] at coordinates u (may be ``None`` when ``batch`` is given).
    u
        The point (n,) [coordinate units; ln θ for log parameters].
    step
        h per coordinate (scalar or (n,)) [coordinate units]. Default 0.05 (±5 % in a log
        parameter). Column i is (r(u + h·e_i) − r(u − h·e_i))/(2h), error O(h²·r‴). Choose h so that
        the response is smooth over ±h and h·|∂r/∂u| stands well above the residual's numerical
        noise (a simulator's time-stepping, a peak jumping bins): with noise ε [SE units], the
        error of a column is ~ε/h.
    lower, upper
        Bounds of u; a coordinate within h of a bound is differenced one-sided inward with the
        second-order formula (3r(u) − 4r(u ∓ h) + r(u ∓ 2h))/(±2h) (r(u) is then evaluated once).
    batch
        Evaluates a list of points at once (e.g. simulator runs in parallel) and returns their
        residual vectors in order; default: ``fun`` one after another.

    Returns
    -------
    JacobianEstimate
        J, r(u) when evaluated, the evaluation count (2n, plus 1 + one per one-sided column), and
        the one-sided columns.
    """
    x = np.asarray(u, dtype=np.float64)
    n = len(x)
    h = np.broadcast_to(np.asarray(step, dtype=np.float64), (n,)).copy()
    if np.any(h <= 0):
        raise ValueError(f"finite-difference steps must be > 0, got {h}")
    lo = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=np.float64)
    hi = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=np.float64)
    if batch is None:
        if fun is None:
            raise ValueError("give fun or batch")
        batch = _serial(fun)
    points: list[FloatArray] = []
    plan: list[tuple[str, int, int]] = []  # (kind, index of first point, sign)
    one: list[int] = []
    need_center = False
    for i in range(n):
        up_ok = x[i] + h[i] <= hi[i]
        dn_ok = x[i] - h[i] >= lo[i]
        if up_ok and dn_ok:
            plan.append(("central", len(points), 1))
            points += [_shift(x, i, h[i]), _shift(x, i, -h[i])]
        else:
            sgn = 1 if up_ok else -1
            if not lo[i] <= x[i] + 2 * sgn * h[i] <= hi[i]:
                raise ValueError(f"coordinate {i}: the bounds [{lo[i]:g}, {hi[i]:g}] are narrower than "
                                 f"two steps of {h[i]:g}; use a smaller step")
            plan.append(("one", len(points), sgn))
            points += [_shift(x, i, sgn * h[i]), _shift(x, i, 2 * sgn * h[i])]
            one.append(i)
            need_center = True
    if need_center:
        points.append(x.copy())
    res = [np.asarray(r, dtype=np.float64) for r in batch(points)]
    if len(res) != len(points):
        raise ValueError(f"batch returned {len(res)} residual vectors for {len(points)} points")
    center = res[-1] if need_center else None
    cols = []
    for i, (kind, k, sgn) in enumerate(plan):
        if kind == "central":
            cols.append((res[k] - res[k + 1]) / (2 * h[i]))
        else:
            assert center is not None
            cols.append(sgn * (-3 * center + 4 * res[k] - res[k + 1]) / (2 * h[i]))
    jac = np.column_stack(cols) if cols else np.zeros((0, 0))
    return JacobianEstimate(jac, center, len(points), one)


def _shift(x: FloatArray, i: int, d: float) -> FloatArray:
    y = x.copy()
    y[i] += d
    return y


def jacobian_log(
    fun: Callable[[FloatArray], FloatArray] | None,
    theta: npt.ArrayLike,
    *,
    step: float | npt.ArrayLike = DEFAULT_STEP,
    lower: npt.ArrayLike | None = None,
    upper: npt.ArrayLike | None = None,
    batch: Batch | None = None,
) -> JacobianEstimate:
    """Central-difference Jacobian ∂r/∂ln|θ| of residuals given as a function of the parameters.

    Parameters
    ----------
    fun
        r(θ): residuals [SE units] at parameter values θ [their configuration units].
    theta
        The point (n,), every value non-zero (a negative parameter is stepped in ln|θ|, keeping its
        sign).
    step
        h in ln|θ| (0.05: θ·e^{±0.05}, a ±5 % change).
    lower, upper
        Bounds of θ (same sign as θ), mapped to ln|θ|.
    batch
        Evaluates a list of parameter vectors at once (see :func:`jacobian`).

    Returns
    -------
    JacobianEstimate
        As :func:`jacobian`, columns per unit of ln|θ| (the relative sensitivity).
    """
    th = np.asarray(theta, dtype=np.float64)
    if np.any(th == 0) or not np.all(np.isfinite(th)):
        raise ValueError("log-space differences need non-zero, finite parameters; difference a "
                         "parameter that can be 0 in its own (linear) coordinate with jacobian()")
    sign = np.sign(th)

    def to_theta(u: FloatArray) -> FloatArray:
        return np.asarray(sign * np.exp(u), dtype=np.float64)

    n = len(th)
    lo_t = np.full(n, -np.inf) if lower is None else np.asarray(lower, dtype=np.float64)
    hi_t = np.full(n, np.inf) if upper is None else np.asarray(upper, dtype=np.float64)
    # |θ| ranges over [max(lo, 0), hi] for a positive θ and [max(−hi, 0), −lo] for a negative one
    a = np.where(sign > 0, np.maximum(lo_t, 0.0), np.maximum(-hi_t, 0.0))
    b = np.where(sign > 0, hi_t, -lo_t)
    with np.errstate(divide="ignore"):
        lo_u = np.log(a)
        hi_u = np.log(np.maximum(b, 0.0))
    if batch is None:
        if fun is None:
            raise ValueError("give fun or batch")
        inner: Batch = _serial(lambda u: np.asarray(fun(to_theta(u)), dtype=np.float64))
    else:
        outer = batch

        def inner(points: Sequence[FloatArray]) -> Sequence[FloatArray]:
            return outer([to_theta(p) for p in points])

    return jacobian(None, np.log(np.abs(th)), step=step, lower=lo_u, upper=hi_u, batch=inner)


# =================================================================================================
# The analysis
# =================================================================================================
@dataclass(frozen=True)
class Direction:
    """One direction of parameter space (a right singular vector of J).

    Attributes
    ----------
    sigma
        1σ along the unit direction [log units]; ``inf`` for an exactly null direction.
    singular_value
        s_k [–].
    components
        Unit-vector components by parameter (those ≥ :data:`COMPONENT_MIN` in magnitude).
    exponents
        The same scaled so the largest is +1: the direction is the product Π θ_j^{e_j}.
    pinned
        σ ≤ the threshold of its members (the data know this combination).
    information
        Target → share of the information along this direction, ‖(J v)_target‖²/s².
    """

    sigma: float
    singular_value: float
    components: dict[str, float]
    exponents: dict[str, float]
    pinned: bool
    information: dict[str, float] = field(default_factory=dict)

    def name(self) -> str:
        """The combination as a product: ``"a × b^-0.9"``."""
        parts = []
        for k, e in self.exponents.items():
            parts.append(k if abs(e - 1.0) < 0.05 else f"{k}^{e:.2g}")
        return " × ".join(parts)

    def factor95(self) -> float:
        """The 95 % interval of the combination as a factor ×/÷ [–] (``inf`` when null)."""
        return factor95(self.sigma)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"name": self.name(), "sigma_log": _num(self.sigma), "factor95": _num(self.factor95()),
                "singular_value": self.singular_value, "components": self.components,
                "exponents": self.exponents, "pinned": self.pinned, "information": self.information}


@dataclass(frozen=True)
class Suggestion:
    """What a candidate target would do for one parameter.

    Attributes
    ----------
    target
        The candidate target (a row label of the candidates' Jacobian).
    sigma_marginal
        The parameter's marginal σ [log units] with that target added.
    identifies
        It would bring the parameter within the threshold.
    """

    target: str
    sigma_marginal: float
    identifies: bool

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"target": self.target, "sigma_log": _num(self.sigma_marginal),
                "identifies": self.identifies}


@dataclass(frozen=True)
class ParameterVerdict:
    """What the targets say about one parameter.

    Attributes
    ----------
    name
        Parameter.
    verdict
        ``"identified"``, ``"only in combination"`` or ``"not identified"``.
    sigma_marginal
        1σ [log units] with every other parameter fitted.
    sigma_conditional
        1σ [log units] with every other parameter known.
    threshold
        The threshold applied [log units].
    reason
        One sentence: why.
    information
        Target → share of (JᵀJ)_ii (which targets see this parameter at all).
    partners
        Parameters it trades off against (members of the unpinned directions it is part of).
    combinations
        Names of the pinned combinations it is part of.
    suggestions
        Candidate targets, best first, with the marginal σ each would give.
    """

    name: str
    verdict: Verdict
    sigma_marginal: float
    sigma_conditional: float
    threshold: float
    reason: str
    information: dict[str, float]
    partners: list[str]
    combinations: list[str]
    suggestions: list[Suggestion]

    @property
    def factor95(self) -> float:
        """The marginal 95 % interval as a factor ×/÷ [–]."""
        return factor95(self.sigma_marginal)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"name": self.name, "verdict": self.verdict,
                "sigma_log_marginal": _num(self.sigma_marginal),
                "sigma_log_conditional": _num(self.sigma_conditional),
                "factor95": _num(self.factor95), "threshold": self.threshold, "reason": self.reason,
                "information": self.information, "partners": self.partners,
                "combinations": self.combinations,
                "suggestions": [s.to_dict() for s in self.suggestions]}


def _num(x: float) -> float | None:
    return x if math.isfinite(x) else None


@dataclass
class Identifiability:
    """The identifiability of a set of parameters by a set of targets.

    Attributes
    ----------
    names
        Parameters (J's columns).
    parameters
        One :class:`ParameterVerdict` each, in order.
    directions
        All SVD directions, best-determined first.
    covariance
        Linearised covariance of u (n × n) [log units²], ``inf`` on the diagonal along null
        directions (off-diagonal terms there set to NaN).
    scale
        The factor the covariance was multiplied by (a reduced χ² after a poor fit; 1 before).
    """

    names: list[str]
    parameters: list[ParameterVerdict]
    directions: list[Direction]
    covariance: FloatArray
    scale: float = 1.0

    def __getitem__(self, name: str) -> ParameterVerdict:
        for p in self.parameters:
            if p.name == name:
                return p
        raise KeyError(name)

    @property
    def identified(self) -> list[str]:
        """Parameters with verdict ``identified``."""
        return [p.name for p in self.parameters if p.verdict == "identified"]

    @property
    def held(self) -> list[str]:
        """Parameters the data cannot pin alone (to be held at their configured values)."""
        return [p.name for p in self.parameters if p.verdict != "identified"]

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready description."""
        return {"parameters": [p.to_dict() for p in self.parameters],
                "directions": [d.to_dict() for d in self.directions], "scale": self.scale,
                "identified": self.identified, "held": self.held}

    def to_text(self) -> str:
        """A table a test engineer reads: one line per parameter, then the combinations."""
        w = max((len(p.name) for p in self.parameters), default=10)
        lines = [f"{'parameter':<{w}}  {'verdict':<20} {'95 % (×/÷)':>11}  reason"]
        for p in self.parameters:
            f = p.factor95
            fs = "∞" if not math.isfinite(f) else f"{f:.3g}"
            lines.append(f"{p.name:<{w}}  {p.verdict:<20} {fs:>11}  {p.reason}")
        held = set(self.held)
        pinned = [d for d in self.directions
                  if d.pinned and len(d.exponents) > 1 and held & set(d.exponents)]
        flat = [d for d in self.directions if not d.pinned]
        for d in pinned:
            lines.append(f"pinned: {d.name()} (×/÷ {d.factor95():.3g})")
        for d in flat:
            f = d.factor95()
            lines.append(f"not constrained: {d.name()} (×/÷ {'∞' if not math.isfinite(f) else f'{f:.3g}'})")
        return "\n".join(lines)


def _groups(labels: Sequence[str] | None, m: int, default: str) -> dict[str, npt.NDArray[np.intp]]:
    if labels is None:
        return {default: np.arange(m)}
    if len(labels) != m:
        raise ValueError(f"{len(labels)} row labels for {m} rows")
    out: dict[str, list[int]] = {}
    for i, g in enumerate(labels):
        out.setdefault(str(g), []).append(i)
    return {k: np.asarray(v, dtype=np.intp) for k, v in out.items()}


def _marginal(jac: FloatArray, scale: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Marginal variances, covariance, singular values and Vᵀ of J (null directions → inf)."""
    n = jac.shape[1]
    if jac.shape[0] == 0:
        return np.full(n, np.inf), np.full((n, n), np.nan), np.zeros(n), np.eye(n)
    _, sv, vt = np.linalg.svd(jac, full_matrices=True)
    s = np.zeros(n)
    s[: len(sv)] = sv
    smax = float(s.max()) if n else 0.0
    null = s <= NULL_RTOL * max(smax, 1e-300)
    inv2 = np.where(null, 0.0, 1.0 / np.where(null, 1.0, s) ** 2)
    cov = scale * (vt.T * inv2) @ vt
    var = np.diag(cov).copy()
    touches = (np.abs(vt[null, :]) > 1e-8).any(axis=0) if np.any(null) else np.zeros(n, dtype=bool)
    var[touches] = np.inf
    cov[touches, :] = np.nan
    cov[:, touches] = np.nan
    cov[touches, touches] = np.inf
    return var, cov, s, vt


def covariance(jac: npt.ArrayLike, *, scale: float = 1.0) -> FloatArray:
    """Linearised covariance s²·(JᵀJ)⁻¹ of the coordinates [coordinate units²].

    Parameters
    ----------
    jac
        J (m × n) of SE-scaled residuals [1/coordinate unit].
    scale
        s² (1 for residuals in SE units).

    Returns
    -------
    numpy.ndarray
        n × n; along a null direction of J (singular value below :data:`NULL_RTOL` of the largest)
        the variances of its members are ``inf`` and their covariances NaN.
    """
    J = np.atleast_2d(np.asarray(jac, dtype=np.float64))
    return _marginal(J, scale)[1]


def identifiability(
    jac: npt.ArrayLike,
    names: Sequence[str],
    *,
    targets: Sequence[str] | None = None,
    candidates: npt.ArrayLike | None = None,
    candidate_targets: Sequence[str] | None = None,
    thresholds: float | Mapping[str, float] = SIGMA_IDENTIFIED,
    scale: float = 1.0,
) -> Identifiability:
    """What the residuals' sensitivities say about each parameter and combination.

    Parameters
    ----------
    jac
        J (m × n): ∂(residual/SE)/∂u [1/coordinate unit], u = ln|θ| for log parameters; rows
        independent unit-variance residuals.
    names
        The n parameter names (J's columns).
    targets
        The target of each row (e.g. ``"pitch_psd"`` for all its band rows, ``"depth_mean"``),
        used to say which targets carry a parameter's information. Default: one target ``"all"``.
    candidates
        J of targets *not* in the fit (k × n, same columns and scaling): what further data would
        give (e.g. a depth channel, another segment at a different speed).
    candidate_targets
        The target of each candidate row (default: ``"candidate 0"``, … per row).
    thresholds
        Largest marginal σ [coordinate units] for "identified": one number or per parameter
        (default :data:`SIGMA_IDENTIFIED`, a 95 % interval within ×/÷ 2).
    scale
        Multiplies the covariance (s² = χ²/ν after a poor fit; 1 before any fit).

    Returns
    -------
    Identifiability
        Verdicts per parameter, the SVD directions, the linearised covariance.

    Notes
    -----
    Linear approximation at the point where J was taken: it can call a parameter identified that
    the data pin only locally (the profile intervals of :mod:`.profile` check that after the fit),
    and its verdicts change with that point when the model is strongly nonlinear.
    """
    J = np.atleast_2d(np.asarray(jac, dtype=np.float64))
    m, n = J.shape
    names = [str(x) for x in names]
    if len(names) != n:
        raise ValueError(f"{len(names)} names for {n} columns")
    if not np.all(np.isfinite(J)):
        raise ValueError("the Jacobian has non-finite entries (a failed run?); fix them first")
    if not scale > 0:
        raise ValueError(f"scale must be > 0, got {scale}")
    if isinstance(thresholds, Mapping):
        thr = {k: float(thresholds.get(k, SIGMA_IDENTIFIED)) for k in names}
    else:
        thr = {k: float(thresholds) for k in names}
    groups = _groups(targets, m, "all")
    var, cov, s, vt = _marginal(J, scale)
    fdiag = np.einsum("ij,ij->j", J, J)
    cond = np.where(fdiag > 0, np.sqrt(scale / np.where(fdiag > 0, fdiag, 1.0)), np.inf)

    dirs: list[Direction] = []
    smax = float(s.max()) if n else 0.0
    for k in np.argsort(-s, kind="stable"):
        v = vt[k]
        sig = math.sqrt(scale) / s[k] if s[k] > NULL_RTOL * max(smax, 1e-300) else math.inf
        members = [i for i in range(n) if abs(v[i]) >= COMPONENT_MIN]
        big = int(np.argmax(np.abs(v)))
        sign = 1.0 if v[big] > 0 else -1.0
        comps = {names[i]: float(sign * v[i]) for i in members}
        expo = {names[i]: float(sign * v[i] / abs(v[big])) for i in
                sorted(members, key=lambda i: -abs(v[i]))}
        jv = J @ v
        tot = float(jv @ jv)
        info = {g: float(jv[rows] @ jv[rows]) / tot for g, rows in groups.items()} if tot > 0 else {}
        pinned = math.isfinite(sig) and sig <= min(thr[names[i]] for i in members)
        dirs.append(Direction(float(sig), float(s[k]), comps, expo, bool(pinned), info))

    cand = None
    cgroups: dict[str, npt.NDArray[np.intp]] = {}
    if candidates is not None:
        cand = np.atleast_2d(np.asarray(candidates, dtype=np.float64))
        if cand.shape[1] != n:
            raise ValueError(f"candidate Jacobian has {cand.shape[1]} columns, expected {n}")
        labels = candidate_targets if candidate_targets is not None else [
            f"candidate {i}" for i in range(cand.shape[0])]
        cgroups = _groups(labels, cand.shape[0], "candidates")

    verdicts: list[ParameterVerdict] = []
    for i, name in enumerate(names):
        sm = math.sqrt(var[i]) if math.isfinite(var[i]) else math.inf
        sc = float(cond[i])
        t = thr[name]
        info = {g: float(J[rows, i] @ J[rows, i]) / fdiag[i] for g, rows in groups.items()} \
            if fdiag[i] > 0 else {}
        mine = [d for d in dirs if name in d.components and len(d.components) > 1]
        combos = [d.name() for d in mine if d.pinned]
        partners = sorted({p for d in mine if not d.pinned for p in d.components if p != name})
        seen = "" if targets is None else "; seen by " + ", ".join(
            f"{g} {100 * f:.0f} %" for g, f in sorted(info.items(), key=lambda x: -x[1]) if f >= 0.01)
        if sm <= t:
            verdict: Verdict = "identified"
            reason = f"95 % within ×/÷ {factor95(sm):.3g}{seen}"
        elif sc <= t:
            verdict = "only in combination"
            with_ = ", ".join(partners) or "the others"
            pinned_txt = f"; the data pin {' and '.join(combos)}" if combos else ""
            reason = (f"alone it would be known to ×/÷ {factor95(sc):.3g}, but it trades off "
                      f"against {with_}{pinned_txt}{seen}")
        else:
            verdict = "not identified"
            reason = ("no target responds to it" if fdiag[i] == 0 else
                      f"even with every other parameter known, only to ×/÷ {factor95(sc):.3g}"
                      f"{seen}")
        sugg: list[Suggestion] = []
        if cand is not None and verdict != "identified":
            for g, rows in cgroups.items():
                jj = np.vstack([J, cand[rows]])
                v2, _, _, _ = _marginal(jj, scale)
                s2 = math.sqrt(v2[i]) if math.isfinite(v2[i]) else math.inf
                sugg.append(Suggestion(g, s2, s2 <= t))
            if len(cgroups) > 1:
                v2, _, _, _ = _marginal(np.vstack([J, cand]), scale)
                s2 = math.sqrt(v2[i]) if math.isfinite(v2[i]) else math.inf
                sugg.append(Suggestion("all candidates", s2, s2 <= t))
            sugg.sort(key=lambda x: x.sigma_marginal)
            good = [x.target for x in sugg if x.identifies]
            reason += (f"; would be identified with {good[0]}" if good else
                       "; none of the candidate targets would identify it")
        verdicts.append(ParameterVerdict(name, verdict, sm, sc, t, reason, info, partners, combos,
                                         sugg))
    return Identifiability(names, verdicts, dirs, cov, scale)


__all__ = [
    "COMPONENT_MIN",
    "DEFAULT_STEP",
    "SIGMA_IDENTIFIED",
    "Z95",
    "Direction",
    "Identifiability",
    "JacobianEstimate",
    "ParameterVerdict",
    "Suggestion",
    "covariance",
    "factor95",
    "identifiability",
    "jacobian",
    "jacobian_log",
]
