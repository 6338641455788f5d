"""The objective: simulations batched through a Runner, residual vectors with their SEs held fixed.

:class:`Objective` evaluates a parameter point on every segment of a fit (one simulation per segment,
all points of a batch and all segments in one :meth:`~trialkit.simulator.parallel.Runner.map`),
caches what each simulation gives on the segments' grids, and turns it into the residual vector of
:mod:`.residuals` with the standard errors of the current **noise reference**: the SEs depend on the
simulation through the coherence and the simulated − measured series, so they are computed at one
point (:meth:`Objective.set_noise`), held fixed while the optimiser runs, and recomputed at its
optimum for one more pass. Held parameters stay at their start (coordinate 0).

Fitting coordinates are those of :class:`~trialkit.simulator.calibrate.fit.Parameters` (ln of the
ratio to the start for a positive or negative parameter, a scaled offset otherwise); ``v`` denotes
the coordinates of the free parameters only, ``u`` the full vector.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import numpy.typing as npt

from ..parallel import Runner
from .errors import CalibrationError
from .features import (
    Features,
    SegmentData,
    drive_variations,
    segment_noise,
    segment_rows,
    simulated_features,
    simulated_on_grid,
    with_drive_systematics,
)
from .model import Model, Response, run_task
from .parameters import Parameters
from .profile import BudgetExhausted
from .residuals import (
    REDUNDANT_WITH_PITCH_PSD,
    TARGETS,
    Residuals,
    SegmentNoise,
    Series,
    TargetRows,
    combine,
    effective_weights,
)

FloatArray = npt.NDArray[np.float64]

PENALTY = 100.0
"""Residual [SE units] given to every row of a parameter set that cannot be simulated (a
configuration the simulator refuses, a run that blows up), so the optimiser steps back."""


class Objective:
    """Residual vectors and finite-difference Jacobians over one or several segments.

    Parameters
    ----------
    model
        The calibration model.
    params
        Every parameter of the analysis (free and held), in the order of ``u``.
    segments
        The segments fitted jointly.
    weights
        Target → weight [–].
    runner
        Where the simulations run.
    step
        Forward-difference step of :meth:`jac` in fitting coordinates (0.03: 3 % in log space).
    progress
        Called with the number of simulations finished in each batch.
    """

    def __init__(self, model: Model, params: Parameters, segments: Sequence[SegmentData],
                 weights: Mapping[str, float], runner: Runner, step: float = 0.03,
                 progress: Callable[[int], None] | None = None) -> None:
        self.model, self.params, self.segments = model, params, list(segments)
        self.weights = effective_weights(weights)
        self.runner, self.step, self.progress = runner, step, progress
        self.free: list[int] = list(range(len(params)))
        self.sims: dict[tuple[float, ...], list[tuple[Series, Features]] | str] = {}
        self.noise: list[SegmentNoise] | None = None
        self.noise_at: tuple[float, ...] | None = None
        self._res: dict[tuple[tuple[float, ...], bool], Residuals] = {}
        self.runs = 0
        self.sim_wall = 0.0
        self._active = 0
        self._busy_since = 0.0
        self.sim_compute = 0.0
        self.speculate = False
        self.failures: list[str] = []
        self.limit: int | None = None
        self._lock = threading.RLock()

    # -- coordinates --------------------------------------------------------------------------------
    def full(self, v: npt.ArrayLike) -> FloatArray:
        """The full coordinate vector ``u`` with the free ones set to ``v`` (held ones at 0).

        Parameters
        ----------
        v
            Coordinates of the free parameters.
        """
        u = np.zeros(len(self.params))
        u[self.free] = np.asarray(v, dtype=np.float64)
        return u

    def values(self, u: FloatArray) -> dict[str, float]:
        """The parameter values (each key's unit) at full coordinates ``u``.

        Parameters
        ----------
        u
            Full fitting coordinates.
        """
        return self.params.values(u)

    # -- simulations ----------------------------------------------------------------------------
    def batch(self, us: Sequence[FloatArray]) -> None:
        """Simulate every point not yet simulated, on every segment, in one batch.

        Parameters
        ----------
        us
            Full coordinate vectors.

        Raises
        ------
        BudgetExhausted
            The batch would exceed :attr:`limit` runs (set while intervals are computed).
        CalibrationError
            The starting configuration cannot be simulated.
        """
        with self._lock:
            todo: list[FloatArray] = []
            for u in us:
                k = tuple(np.asarray(u, dtype=np.float64))
                if k not in self.sims and k not in [tuple(t) for t in todo]:
                    todo.append(np.asarray(u, dtype=np.float64))
            if not todo:
                return
            n_runs = len(todo) * len(self.segments)
            if self.limit is not None and self.runs + n_runs > self.limit:
                raise BudgetExhausted
            self.runs += n_runs
            # wall time with at least one batch running (batches of concurrent profiles overlap)
            if self._active == 0:
                self._busy_since = time.perf_counter()
            self._active += 1
        tasks = [(self.model, self.values(u), seg.drive) for u in todo for seg in self.segments]
        try:
            resps = self.runner.map(run_task, tasks)
        finally:
            with self._lock:
                self._active -= 1
                if self._active == 0:
                    self.sim_wall += time.perf_counter() - self._busy_since
        with self._lock:
            ns = len(self.segments)
            for i, u in enumerate(todo):
                got = resps[i * ns:(i + 1) * ns]
                bad = next((r for r in got if isinstance(r, str)), None)
                if bad is not None:
                    if not self.sims:
                        raise CalibrationError("the starting configuration cannot be simulated: "
                                               f"{bad}")
                    self.failures.append(str(bad))
                    self.sims[tuple(u)] = str(bad)
                    continue
                out = []
                for seg, r in zip(self.segments, got, strict=True):
                    assert isinstance(r, Response)
                    self.sim_compute += r.wall_s
                    s = simulated_on_grid(r, seg)
                    try:
                        out.append((s, simulated_features(s, seg)))
                    except CalibrationError as e:
                        if not self.sims:
                            raise
                        self.failures.append(str(e))
                        out = []
                        break
                self.sims[tuple(u)] = out if out else "non-finite simulation"
        if self.progress:
            self.progress(len(tasks))

    def simulated(self, u: FloatArray) -> list[tuple[Series, Features]] | None:
        """What the simulations at ``u`` gave per segment (``None``: the point failed).

        Parameters
        ----------
        u
            Full coordinates (simulated first if needed).
        """
        self.batch([u])
        got = self.sims[tuple(np.asarray(u, dtype=np.float64))]
        return None if isinstance(got, str) else got

    # -- noise reference ------------------------------------------------------------------------
    def set_noise(self, u: FloatArray) -> None:
        """Compute every row's SE from the simulations at ``u`` and hold them fixed.

        Parameters
        ----------
        u
            Full coordinates (a point that simulates).
        """
        got = self.simulated(u)
        if got is None:
            raise CalibrationError("the noise reference point cannot be simulated")
        base = [segment_noise(seg, s) for seg, (s, _) in zip(self.segments, got, strict=True)]
        base = self._drive_systematics(u, got, base)
        with self._lock:
            self.noise = base
            self.noise_at = tuple(np.asarray(u, dtype=np.float64))
            self._res.clear()

    def _drive_systematics(self, u: FloatArray, got: Sequence[tuple[Series, Features]],
                           base: list[SegmentNoise]) -> list[SegmentNoise]:
        """``base`` with each drive's stated uncertainties carried into its rows.

        One batch of :func:`~.features.drive_variations` runs at ``u``
        (:func:`~.features.with_drive_systematics`).
        """
        vals = self.values(u)
        plan = [(k, source, drive) for k, seg in enumerate(self.segments)
                for source, drive in drive_variations(seg)]
        if not plan:
            return base
        t0 = time.perf_counter()
        resps = self.runner.map(run_task, [(self.model, vals, d) for _, _, d in plan])
        with self._lock:
            self.sim_wall += time.perf_counter() - t0
            self.runs += len(plan)
        out = list(base)
        for k, seg in enumerate(self.segments):
            moved = [(src, r) for (j, src, _), r in zip(plan, resps, strict=True) if j == k]
            if moved:
                out[k], bad = with_drive_systematics(seg, out[k], got[k][1], moved)
                self.failures += bad
        return out

    def rows(self, u: FloatArray) -> list[dict[str, TargetRows]] | None:
        """Per segment, every target's rows at ``u`` with the current SEs (``None``: failed).

        Parameters
        ----------
        u
            Full coordinates.
        """
        if self.noise is None:
            self.set_noise(u)
        assert self.noise is not None
        got = self.simulated(u)
        if got is None:
            return None
        return [segment_rows(f, seg, nz) for (_, f), seg, nz in zip(got, self.segments, self.noise,
                                                                      strict=True)]

    def residuals(self, u: FloatArray, *, every: bool = False) -> Residuals:
        """The residuals at ``u`` with the current SEs.

        Parameters
        ----------
        u
            Full coordinates.
        every
            Weight every target 1 (but :func:`~.residuals.effective_weights`' rule), to see targets
            the fit leaves out (the identifiability's candidates).
        """
        k = (tuple(np.asarray(u, dtype=np.float64)), every)
        with self._lock:
            if k in self._res:
                return self._res[k]
        rows = self.rows(u)
        w = {t: 1.0 for t in TARGETS} if every else self.weights
        if rows is None:
            assert self.noise_at is not None  # the reference point simulates
            m = len(self.residuals(np.asarray(self.noise_at), every=every).vector)
            res = Residuals.penalty(m, PENALTY)
        else:
            res = combine(rows, w)
        with self._lock:
            self._res[k] = res
        return res

    def vector(self, u: FloatArray) -> FloatArray:
        """The weighted residual vector at full coordinates ``u`` [SE units].

        Parameters
        ----------
        u
            Full coordinates.
        """
        return self.residuals(u).vector

    # -- in the free coordinates (what the optimisers see) -------------------------------------
    def _steps(self, u: FloatArray, cols: Sequence[int]) -> list[FloatArray]:
        out = []
        for i in cols:
            s = self.params.specs[i]
            _lo, hi = s.u_bounds()
            h = self.step if u[i] + self.step <= hi else -self.step
            v = u.copy()
            v[i] += h
            out.append(v)
        return out

    def fun(self, v: FloatArray) -> FloatArray:
        """The residual vector at free coordinates ``v`` [SE units].

        Parameters
        ----------
        v
            Free coordinates.
        """
        u = self.full(v)
        self.batch([u, *self._steps(u, self.free)] if self.speculate else [u])
        return self.vector(u)

    def fun_ahead(self, v: FloatArray, cols: Sequence[int]) -> FloatArray:
        """The residual vector at ``v``, the Jacobian steps of columns ``cols`` run in the same batch.

        What an inner fit of a profile calls: its next request is those columns' Jacobian, and
        running the steps with the point keeps every worker busy.

        Parameters
        ----------
        v
            Free coordinates.
        cols
            Columns (indices into the free coordinates) whose steps to run along.
        """
        u = self.full(v)
        self.batch([u, *self._steps(u, [self.free[c] for c in cols])])
        return self.vector(u)

    def jac(self, v: FloatArray) -> FloatArray:
        """The forward-difference Jacobian at ``v`` [SE units per coordinate unit].

        Parameters
        ----------
        v
            Free coordinates.
        """
        return self.jac_columns(v, list(range(len(self.free))))

    def jac_columns(self, v: FloatArray, cols: list[int]) -> FloatArray:
        """Forward-difference Jacobian columns ``cols`` (indices into the free coordinates).

        Parameters
        ----------
        v
            Free coordinates.
        cols
            The columns wanted.
        """
        u = self.full(v)
        full_cols = [self.free[c] for c in cols]
        steps = self._steps(u, full_cols)
        self.batch([u, *steps])
        r0 = self.vector(u)
        out = [(self.vector(w) - r0) / float(w[i] - u[i]) for i, w in zip(full_cols, steps,
                                                                         strict=True)]
        return np.column_stack(out) if out else np.zeros((len(r0), 0))

    # -- identifiability ------------------------------------------------------------------------
    def candidate_rows(self, u: FloatArray) -> tuple[FloatArray, list[str]]:
        """Rows of the targets the fit leaves out but the segments have, at ``u`` [SE units].

        Parameters
        ----------
        u
            Full coordinates.

        Returns
        -------
        tuple
            The rows (the targets with weight 0 whose rows exist, less those redundant with the
            pitch PSD when it is fitted) and their target labels.
        """
        res = self.residuals(u, every=True)
        skip = set(REDUNDANT_WITH_PITCH_PSD) if self.weights.get("pitch_psd", 0) > 0 else set()
        vals, labels = [], []
        for b in res.blocks:
            if self.weights.get(b.target, 0.0) == 0 and b.target not in skip:
                vals.append(b.scaled)
                labels += [b.target] * b.rows
        return (np.concatenate(vals) if vals else np.zeros(0)), labels

    def unlogged(self, u: FloatArray) -> dict[str, tuple[float, float]]:
        """Means the model simulates but the trial did not log, with a typical sensor's SE.

        Parameters
        ----------
        u
            Full coordinates.

        Returns
        -------
        dict
            Target (``depth_mean``, ``lead_depth_mean``, ``tension_mean``) → (the simulated mean
            over the segments [m or N], the SE a typical sensor would give it [m or N]: a pressure
            sensor with the stated density, atmosphere and offset; a load cell with the stated
            calibration).
        """
        got = self.simulated(u)
        if got is None:
            return {}
        out: dict[str, tuple[float, float]] = {}
        for name, attr in (("depth_mean", "depth_mean"), ("lead_depth_mean", "lead_depth_mean"),
                           ("tension_mean", "tension_mean")):
            if any(getattr(seg.measured, attr) is not None for seg in self.segments):
                continue
            vals = [getattr(f, attr) for _, f in got]
            if any(v is None for v in vals):
                continue
            mean = float(np.mean(vals))
            o = self.segments[0].options
            if name == "tension_mean":
                se = o.sigma_tension * abs(mean)
            else:
                se = math.sqrt(o.sigma_depth_sensor**2 + (o.sigma_p_atm / (o.water_density *
                               o.gravity))**2 + (abs(mean) * o.sigma_density / o.water_density)**2)
            out[name] = (mean, se)
        return out


__all__ = ["PENALTY", "Objective"]
