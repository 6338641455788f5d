"""Validation: the fitted model predicts held-out segments; one verdict.

Each held-out segment gets the same rows, standard errors and χ² per target as the fitted ones
(its SEs from its own records and the fitted simulation over it), with the starting and the fitted
parameters (:func:`validate_segments`). The fitted parameters are known only to their covariance
Σ, so their prediction of a held-out segment is too: with J_v the segment's rows' sensitivity to
them (forward differences, one run per fitted parameter), the rows have covariance I + J_v·Σ·J_vᵀ,
and the **predictive χ²** rᵀ(I + J_v·Σ·J_vᵀ)⁻¹r is what the verdict (:func:`verdict`) tests: on
every segment it must not exceed s²·χ²_m(level), the ``level`` quantile of χ² with m (its rows)
degrees of freedom, times the fit's reduced χ² s² when the fit's intervals were scaled by it (a
model error the fit showed, expected again). Otherwise it names the segment and the target that
is furthest off, in the target's unit. The plain χ² per target is reported beside it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.stats

from ..parallel import Runner
from .features import (
    SegmentData,
    drive_variations,
    segment_noise,
    segment_rows,
    simulated_features,
    simulated_on_grid,
    with_drive_systematics,
)
from .fit import FD_STEP, LEVEL, SegmentMisfit, misfit_of
from .model import Model, ok, run_task
from .parameters import ParamSpec
from .residuals import TARGETS, combine, effective_weights

FloatArray = npt.NDArray[np.float64]


def validate_segments(
    model: Model, start: Mapping[str, float], fitted: Mapping[str, float],
    segments: Sequence[SegmentData], weights: Mapping[str, float], runner: Runner, *,
    specs: Sequence[ParamSpec] = (), v_hat: npt.ArrayLike | None = None,
    cov: npt.ArrayLike | None = None,
) -> list[SegmentMisfit]:
    """Misfits and χ² on held-out segments with the starting and the fitted parameters.

    Parameters
    ----------
    model
        The calibration model.
    start, fitted
        Key → starting and fitted value (the key's unit).
    segments
        The held-out segments.
    weights
        Target → weight [–] (which targets count in the verdict).
    runner
        Where the simulations run (all of them in one batch).
    specs, v_hat, cov
        The fitted parameters' specs, best fit [fitting units] and covariance [fitting units²]
        (:attr:`~trialkit.simulator.calibrate.fit.SegmentFit.covariance`): with them each
        segment also gets its predictive χ² (one more run per fitted parameter).

    Returns
    -------
    list of SegmentMisfit
        One per segment; the SEs are those of the fitted simulation over it.
    """
    n = len(specs) if cov is not None and v_hat is not None else 0
    vh = np.zeros(0) if v_hat is None else np.asarray(v_hat, dtype=np.float64)
    steps = []
    for k in range(n):
        _, hi = specs[k].u_bounds()
        h = FD_STEP if vh[k] + FD_STEP <= hi else -FD_STEP
        steps.append((k, h, {**fitted, specs[k].name: specs[k].from_u(float(vh[k] + h))}))
    per = 2 + n
    tasks = []
    varied = [drive_variations(v) for v in segments]
    for v in segments:
        tasks += [(model, dict(start), v.drive), (model, dict(fitted), v.drive)]
        tasks += [(model, dict(vals), v.drive) for _, _, vals in steps]
    extra = [(model, dict(fitted), d) for var in varied for _, d in var]
    resps_all = runner.map(run_task, tasks + extra)
    resps, rest = resps_all[:len(tasks)], list(resps_all[len(tasks):])
    w = effective_weights(weights)
    every = {t: 1.0 for t in TARGETS}
    out = []
    for i, v in enumerate(segments):
        s0 = simulated_on_grid(ok(resps[per * i]), v)
        s1 = simulated_on_grid(ok(resps[per * i + 1]), v)
        nz = segment_noise(v, s1)
        mine, rest = rest[:len(varied[i])], rest[len(varied[i]):]
        if mine:
            nz, _ = with_drive_systematics(v, nz, simulated_features(s1, v),
                                           [(src, r) for (src, _), r in zip(varied[i], mine,
                                                                            strict=True)])
        before = combine([segment_rows(simulated_features(s0, v), v, nz)], every)
        after = combine([segment_rows(simulated_features(s1, v), v, nz)], every)
        mis = misfit_of(v.label, v, before, after, w)
        if n:
            r = combine([segment_rows(simulated_features(s1, v), v, nz)], w).vector
            cols = []
            for j, (_, h, _) in enumerate(steps):
                sj = simulated_on_grid(ok(resps[per * i + 2 + j]), v)
                rj = combine([segment_rows(simulated_features(sj, v), v, nz)], w).vector
                cols.append((rj - r) / h)
            jv = np.column_stack(cols)
            c = np.eye(len(r)) + jv @ np.asarray(cov, dtype=np.float64) @ jv.T
            mis.chi2_predictive = float(r @ np.linalg.solve(c, r))
        out.append(mis)
    return out


@dataclass
class ValidationVerdict:
    """One line on whether the held-out segments confirm the fit.

    Attributes
    ----------
    validated
        True when every held-out segment's χ² is within its limit; ``None`` without segments.
    text
        ``"validated: …"`` or ``"not validated: <segment> <target> off by …"``.
    level
        The level of the limit [–].
    scale
        s² the limits were multiplied by (1 unless the fit's intervals were scaled).
    segments
        Per segment: ``label``, ``chi2``, ``rows``, ``limit``, ``ok`` and the worst ``target``
        with its misfit ``off_by`` (target unit) and χ².
    """

    validated: bool | None
    text: str
    level: float
    scale: float
    segments: list[dict[str, Any]] = field(default_factory=list)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready values."""
        return {"validated": self.validated, "text": self.text, "level": self.level,
                "scale": self.scale, "segments": self.segments}


def verdict(misfits: Sequence[SegmentMisfit], *, scale: float = 1.0,
            level: float = LEVEL) -> ValidationVerdict:
    """The validation verdict from the held-out segments' χ².

    Parameters
    ----------
    misfits
        :func:`validate_segments`' results.
    scale
        The fit's s² when its intervals were scaled by it (else 1).
    level
        Level of the χ²_m quantile [–].

    Returns
    -------
    ValidationVerdict
    """
    pct = f"{100 * level:g} %"
    if not misfits:
        return ValidationVerdict(None, "no validation segments (give held-out segments to judge "
                                       "the fit on data it was not fitted to)", level, scale)
    rows: list[dict[str, Any]] = []
    for m in misfits:
        n = m.n_rows
        chi = m.chi2 if m.chi2_predictive is None else m.chi2_predictive
        limit = scale * float(scipy.stats.chi2.ppf(level, max(n, 1)))
        worst, worst_excess = None, -math.inf
        for t in m.fitted_targets:
            mt = m.rows.get(t, 0)
            if mt == 0:
                continue
            lim_t = scale * float(scipy.stats.chi2.ppf(level, mt))
            ex = m.chi2_after.get(t, 0.0) / lim_t
            if ex > worst_excess:
                worst, worst_excess = t, ex
        rows.append({"label": m.label, "chi2": chi, "chi2_plain": m.chi2, "rows": n,
                     "predictive": m.chi2_predictive is not None, "limit": limit,
                     "ok": bool(chi <= limit), "target": worst,
                     "off_by": None if worst is None else m.after.get(worst),
                     "target_chi2": None if worst is None else m.chi2_after.get(worst),
                     "target_rows": None if worst is None else m.rows.get(worst)})
    scaled = f", × s² = {scale:.3g} (the fit's reduced χ²)" if scale != 1.0 else ""
    bad = [r for r in rows if not r["ok"]]
    what = "predictive χ²" if any(r["predictive"] for r in rows) else "χ²"
    if not bad:
        parts = "; ".join(f"{r['label']} s {what} = {r['chi2']:.3g} for {r['rows']} rows ≤ "
                          f"{r['limit']:.3g}" for r in rows)
        return ValidationVerdict(True, f"validated: {parts} ({pct} quantile of χ²_m{scaled})",
                                 level, scale, rows)
    r = max(bad, key=lambda r: r["chi2"] / r["limit"])
    t = r["target"]
    unit = TARGETS[t][0] if t in TARGETS else ""
    off = r["off_by"]
    off_txt = "?" if off is None or not math.isfinite(off) else f"{off:+.3g} {unit}"
    if t in ("pitch_psd", "accel_psd") and off is not None and math.isfinite(off):
        off_txt = f"{off:.3g} {unit} RMS"
    text = (f"not validated: {r['label']} s {t} off by {off_txt} (χ² = {r['target_chi2']:.3g} for "
            f"{r['target_rows']} rows; the segment's {what} = {r['chi2']:.3g} for {r['rows']} rows "
            f"> {r['limit']:.3g}, the {pct} quantile of χ²_{r['rows']}{scaled})")
    return ValidationVerdict(False, text, level, scale, rows)


__all__ = ["ValidationVerdict", "validate_segments", "verdict"]
