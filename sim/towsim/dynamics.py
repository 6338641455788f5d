"""Dynamic runs with the tow point prescribed.

The tow point moves with regular or JONSWAP heave, or as a measured heave/speed series; the run
starts from the steady state and is integrated with RK4 on the O(N) chain of :mod:`towsim.kernel`.

Every run starts at ``t = 0`` in the steady shape at the initial tow speed (heave ramped in over
``tow.ramp_time``); its streams share the time base ``"source"`` (seconds from the start). The step
choice, records, chunked driver and streams are the shared plumbing of :mod:`towsim.run`;
:func:`towsim.simulate` dispatches here for ``tow.mode = "prescribed"``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import kernel as K
from .config import Config, ConfigError
from .errors import SimulationError
from .model import build_chain
from .run import (
    ChainRecords,
    RecordPlan,
    SimResult,
    build_streams,
    choose_dt,
    run_in_chunks,
    run_stats,
    steady_start,
    summarise,
)
from .steady import warm_up


@dataclass
class TowMotion:
    """A measured tow-point motion (from a trial stream) that drives the run.

    Parameters
    ----------
    t : numpy.ndarray
        Sample times [s], strictly increasing (any origin; the run starts at ``t[0]``).
    heave : numpy.ndarray
        Vertical displacement of the tow point [m], up positive (its first value is the reference).
    speed : numpy.ndarray or None
        Velocity along the track through the water [m/s], forward positive, or ``None`` to hold
        ``tow.speed``. It may go negative: a wave glider's submerged glider surges by more than
        its mean speed and moves backwards for part of each wave.

    Raises
    ------
    ConfigError
        A series of the wrong shape, with NaN/inf values, fewer than 4 samples, times not strictly
        increasing (one line naming the series, its unit and the sample).
    """

    t: np.ndarray
    heave: np.ndarray
    speed: np.ndarray | None = None

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.heave = np.asarray(self.heave, dtype=float)
        if self.speed is not None:
            self.speed = np.asarray(self.speed, dtype=float)
        for name, arr in (("t", self.t), ("heave", self.heave), ("speed", self.speed)):
            if arr is None:
                continue
            if arr.ndim != 1 or len(arr) != len(self.t):
                raise ConfigError(
                    f"tow motion {name}: expected a 1-D series as long as t "
                    f"({len(self.t)} samples), got shape {arr.shape}"
                )
            bad = np.flatnonzero(~np.isfinite(arr))
            unit = {"t": "s", "heave": "m", "speed": "m/s"}[name]
            if len(bad):
                k = int(bad[0])
                tk = self.t[k] if np.isfinite(self.t[k]) else float("nan")
                raise ConfigError(
                    f"tow motion {name} [{unit}]: "
                    f"NaN or infinite value at sample {k} (t = {tk:g} s); "
                    f"{len(bad)} bad samples; fill or cut the gap before simulating"
                )
        if len(self.t) < 4:
            raise ConfigError(f"tow motion t [s]: expected at least 4 samples, got {len(self.t)}")
        if np.any(np.diff(self.t) <= 0):
            k = int(np.flatnonzero(np.diff(self.t) <= 0)[0]) + 1
            raise ConfigError(
                f"tow motion t [s]: expected strictly increasing times "
                f"(sample {k} at {self.t[k]:g} s)"
            )


# ------------------------------------------------------------------------------------------------
# tow-point kinematics on the half-step grid
# ------------------------------------------------------------------------------------------------
def _ramp(t: np.ndarray, tr: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    if tr <= 0:
        one = np.ones_like(t)
        return one, np.zeros_like(t), np.zeros_like(t)
    x = np.clip(t / tr, 0.0, 1.0)
    inside = (t > 0) & (t < tr)
    r = x * x * (3 - 2 * x)
    r1 = np.where(inside, 6 * x * (1 - x) / tr, 0.0)
    r2 = np.where(inside, (6 - 12 * x) / tr**2, 0.0)
    return r, r1, r2


def jonswap_components(
    hs: float,
    tp: float,
    gamma: float,
    seed: int,
    n: int = 256,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The components of a JONSWAP heave record (4·sqrt(m0) = ``hs`` exactly).

    Parameters
    ----------
    hs : float
        Significant height [m].
    tp : float
        Peak period [s].
    gamma : float
        Peak enhancement factor [-].
    seed : int
        Seed of the random phases.
    n : int
        Number of components, evenly spaced over 0.5–4 times the peak frequency.

    Returns
    -------
    f : numpy.ndarray
        Frequencies [Hz].
    amp : numpy.ndarray
        Amplitudes [m].
    phase : numpy.ndarray
        Phases [rad].
    """
    fp = 1.0 / tp
    f = np.linspace(0.5 * fp, 4.0 * fp, n)
    df = f[1] - f[0]
    sig = np.where(f <= fp, 0.07, 0.09)
    s = (
        f**-5.0
        * np.exp(-1.25 * (fp / f) ** 4)
        * gamma ** np.exp(-((f - fp) ** 2) / (2 * sig**2 * fp**2))
    )
    m0 = np.sum(s) * df
    s *= (hs / 4.0) ** 2 / m0
    amp = np.sqrt(2.0 * s * df)
    phase = np.random.default_rng(seed).uniform(0, 2 * np.pi, n)
    return f, amp, phase


def _sines(
    t: np.ndarray, f: np.ndarray, a: np.ndarray, ph: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    z = np.zeros_like(t)
    v = np.zeros_like(t)
    acc = np.zeros_like(t)
    for fk, ak, pk in zip(f, a, ph, strict=True):
        w = 2 * np.pi * fk
        arg = w * t + pk
        sn, cs = np.sin(arg), np.cos(arg)
        z += ak * sn
        v += ak * w * cs
        acc -= ak * w * w * sn
    return z, v, acc


def tow_kinematics(
    cfg: Config, t: np.ndarray, motion: TowMotion | None = None
) -> dict[str, np.ndarray]:
    """The prescribed tow point's motion at given times.

    Parameters
    ----------
    cfg : Config
        ``tow.*`` (speed, depth, heave, ramp) and ``run.seed``.
    t : numpy.ndarray
        Times [s] from the run start.
    motion : TowMotion, optional
        A measured series that replaces the configured heave (and speed, if it has one).

    Returns
    -------
    dict
        ``x``, ``z`` [m], ``vx``, ``vz`` [m/s], ``ax``, ``az`` [m/s²] of the tow point (z up, the
        mean at ``-tow.depth``), each like ``t``.
    """
    depth = cfg["tow.depth"]
    tr = cfg["tow.ramp_time"]
    r, r1, r2 = _ramp(t, tr)
    if motion is not None:
        from scipy.interpolate import CubicSpline

        tm = motion.t - motion.t[0]
        hs = CubicSpline(tm, motion.heave - motion.heave[0])
        h, h1, h2 = hs(t), hs(t, 1), hs(t, 2)
        if motion.speed is not None:
            ss = CubicSpline(tm, motion.speed)
            anti = ss.antiderivative()
            x, vx, ax = anti(t) - anti(0.0), ss(t), ss(t, 1)
        else:
            u = cfg["tow.speed"]
            x, vx, ax = u * t, np.full_like(t, u), np.zeros_like(t)
    else:
        u = cfg["tow.speed"]
        x, vx, ax = u * t, np.full_like(t, u), np.zeros_like(t)
        if cfg["tow.heave_spectrum"] == "jonswap":
            f, a, ph = jonswap_components(
                cfg["tow.hs"], cfg["tow.tp"], cfg["tow.gamma"], cfg["run.seed"]
            )
        else:
            amp = cfg["tow.heave_amplitude"]
            f = np.array([1.0 / cfg["tow.heave_period"]])
            a = np.array([amp])
            ph = np.zeros(1)
        h, h1, h2 = _sines(t, f, a, ph)
    z = -depth + r * h
    vz = r1 * h + r * h1
    az = r2 * h + 2 * r1 * h1 + r * h2
    return {"x": x, "z": z, "vx": vx, "vz": vz, "ax": ax, "az": az}


# ------------------------------------------------------------------------------------------------
# the run
# ------------------------------------------------------------------------------------------------
def simulate_prescribed(
    cfg: Config,
    *,
    tow_motion: TowMotion | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run the chain from its steady state with the tow point moving as prescribed.

    The tow point moves at ``tow.speed`` with regular or JONSWAP heave (``tow.*``), or as a measured
    series; :func:`towsim.simulate` calls this for ``tow.mode = "prescribed"``.

    Parameters
    ----------
    cfg : Config
        The configuration.
    tow_motion : TowMotion, optional
        A measured tow-point heave [m] / speed [m/s] series that replaces ``tow.*`` heave (the run
        then spans the series, or ``run.duration`` [s] if shorter).
    progress : callable, optional
        Called with the completed fraction (0–1) during the run.

    Returns
    -------
    SimResult
        Streams (SI, radians, time from 0 s), summary, effective config, starting steady state.

    Raises
    ------
    SimulationError
        The run blew up (the message names the parameter to change).
    """
    warm_up()
    chain = build_chain(cfg)
    duration = cfg["run.duration"]
    if tow_motion is not None:
        duration = min(duration, float(tow_motion.t[-1] - tow_motion.t[0]))
        u0 = float(tow_motion.speed[0]) if tow_motion.speed is not None else cfg["tow.speed"]
    else:
        u0 = cfg["tow.speed"]
    urel = u0 - cfg["environment.current"]
    theta0, _, st = steady_start(chain, urel + chain.env[0], urel)
    t_dt = time.perf_counter()
    dt, limit = choose_dt(cfg, chain, st.tension, urel, theta0, base_speed=u0)
    dt_wall = time.perf_counter() - t_dt
    plan = RecordPlan.for_run(cfg, duration, dt)
    rec_every, nsteps, nrec = plan.rec_every, plan.nsteps, plan.nrec
    tgrid = np.arange(2 * nsteps + 1) * (0.5 * dt)
    kin = tow_kinematics(cfg, tgrid, tow_motion)
    bv = np.ascontiguousarray(np.vstack([kin["vx"], kin["vz"]]))
    ba = np.ascontiguousarray(np.vstack([kin["ax"], kin["az"]]))
    n = chain.n
    rec = ChainRecords.empty(nrec, n)
    max_rate = cfg["run.max_step_growth"]
    # warm the integrator (load from the numba cache) outside the timed region
    K.integrate_prescribed(
        theta0, np.zeros(n), chain.seg, chain.body, chain.env, dt, 0, 1, bv[:, :1], ba[:, :1],
        max_rate, rec.theta[:1], rec.omega[:1], rec.alpha[:1], rec.force[:1],
    )
    state = [theta0.copy(), np.zeros(n)]

    def advance(r0: int, r1: int) -> int:
        k0, k1 = r0 * rec_every, r1 * rec_every
        bad = K.integrate_prescribed(
            state[0], state[1], chain.seg, chain.body, chain.env, dt, k1 - k0, rec_every,
            bv[:, 2 * k0 : 2 * k1 + 1], ba[:, 2 * k0 : 2 * k1 + 1], max_rate,
            rec.theta[r0 : r1 + 1], rec.omega[r0 : r1 + 1], rec.alpha[r0 : r1 + 1],
            rec.force[r0 : r1 + 1],
        )
        state[:] = [rec.theta[r1].copy(), rec.omega[r1].copy()]
        return int(bad)

    def blew_up(step: int) -> None:
        raise SimulationError(
            f"run blew up at t = {step * dt:.3g} s: run.dt = {dt:g} s is more than this "
            f"configuration can hold (estimated limit {limit:.3g} s); set run.dt below "
            f"{0.5 * limit:.3g} s or "
            "'auto', or lengthen vertical_cable.segment_length / wave_section.segment_length"
        )

    wall = run_in_chunks(nrec, rec_every, advance, blew_up, progress)
    t_rec = plan.times
    kin_rec = {k: v[:: 2 * rec_every][:nrec] for k, v in kin.items()}
    streams = build_streams(cfg, chain, t_rec, rec.theta, rec.omega, rec.alpha, rec.force,
                            kin_rec)
    summary = summarise(cfg, streams, st)
    summary.update(run_stats(plan, limit, n, wall, st.wall_time_s, dt_wall))
    return SimResult(streams, summary, cfg, st, {"tow_motion": tow_motion is not None})
