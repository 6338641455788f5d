"""Dynamic runs: the tow point prescribed (regular or JONSWAP heave, or a measured heave/speed
series), starting from the steady state, integrated with RK4 on the O(N) chain of
:mod:`towsim.kernel`.

Every run starts at ``t = 0`` in the steady shape at the initial tow speed (heave ramped in over
``tow.ramp_time``); its streams share the time base ``"source"`` (seconds from the start).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import kernel as K
from .config import Config, ConfigError, load_config
from .frames import imu_frd
from .model import Chain, build_chain, pitch_of
from .steady import SteadyResult, _warm_up, solve_chain, steady_result

Streams = dict[str, tuple[dict[str, np.ndarray], dict[str, str]]]


class SimulationError(ConfigError):
    """A run blew up with this configuration; the message says which parameter to change."""


@dataclass
class TowMotion:
    """A measured tow-point motion (from a trial stream) that drives the run.

    Attributes
    ----------
    t
        Sample times [s], strictly increasing (any origin; the run starts at ``t[0]``).
    heave
        Vertical displacement of the tow point [m], up positive (its first value is the reference).
    speed
        Forward speed through the water [m/s], or ``None`` to hold ``tow.speed``.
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
        if self.speed is not None and np.any(self.speed < 0):
            raise ConfigError("tow motion speed [m/s]: expected values >= 0")


@dataclass
class SimResult:
    """The outcome of :func:`simulate`.

    Attributes
    ----------
    streams
        name → (columns incl. ``t`` [s], units): ``tow_point``, ``lead_fish``, ``towed_body``,
        ``imu``, ``tension``, ``shape`` (plus ``float``/``glider`` in glider mode).
    summary
        Scalars (terminal_depth_m, layback_m, tow_tension_n, sim_time_s, wall_time_s, dt_s, ...).
    config
        The effective configuration.
    steady
        The steady state the run started from.
    """

    streams: Streams
    summary: dict[str, Any]
    config: Config
    steady: SteadyResult
    extra: dict[str, Any] = field(default_factory=dict)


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
    """Frequencies [Hz], amplitudes [m] and phases [rad] of a JONSWAP sea of significant height
    ``hs``
    [m] and peak period ``tp`` [s] (4·sqrt(m0) = hs exactly), random phases seeded by ``seed``."""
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
    """Tow-point x, z [m], vx, vz [m/s], ax, az [m/s²] at times ``t`` [s] from the run start."""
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
# time step
# ------------------------------------------------------------------------------------------------
DT_SAFETY = 0.7
"""Fraction of the estimated RK4 stability limit that ``run.dt = "auto"`` uses."""


def stable_dt(chain: Chain, tension: np.ndarray, speed: float) -> float:
    """Estimated explicit-RK4 stability limit [s] of the chain about its steady state.

    Three local rates are bounded (RK4 holds |λ·dt| ≤ 2.8 on the imaginary axis, 2.78 on the real):
    the zigzag mode of rigid segments under tension ``ω = 2·sqrt(3)·sqrt(T/m')/l`` (each segment
    turning about its centre, ``J = m'·l³/12`` plus the end items, against ``T·l``; tension T [N],
    mass + added mass per length m' [kg/m]; it matches the largest eigenvalue of the linearised
    baseline, 170 rad/s), quadratic-drag damping ``λ = 2·½ρCd·d·|v|/m'`` and hinge spring/damper
    rates on the segment's own inertia.
    """
    seg = chain.seg
    l = seg[:, K.S_L]
    mprime = seg[:, K.S_ML] + seg[:, K.S_MAN]
    ok = np.arange(chain.n) < chain.n - 1  # cable segments (the body is heavy and short-lived)
    mp_in = np.concatenate([[0.0], seg[:-1, K.S_MP]])  # item at the inboard hinge
    jc = mprime * l**3 / 12.0 + (seg[:, K.S_MP] + mp_in) * (l / 2) ** 2
    omega_s = np.sqrt(np.maximum(tension, 1e-9) * l / jc)
    lam_d = 2.0 * seg[:, K.S_KN] * max(abs(speed), 0.05) / mprime
    j = mprime * l**3 / 12.0 + seg[:, K.S_MP] * (l / 2) ** 2
    kh = seg[:, K.S_KH].copy()
    kh_next = np.append(kh[1:], 0.0)
    ch = seg[:, K.S_CH]
    ch_next = np.append(ch[1:], 0.0)
    omega_h = np.sqrt(2.0 * (kh + kh_next) / j)
    lam_h = 2.0 * (ch + ch_next) / j
    lim = np.minimum.reduce(
        [
            2.8 / np.maximum(omega_s, 1e-12),
            2.78 / np.maximum(lam_d, 1e-12),
            2.8 / np.maximum(omega_h, 1e-12),
            2.78 / np.maximum(lam_h, 1e-12),
        ]
    )
    return float(np.min(lim[ok]))


def rk4_limit(lam: np.ndarray) -> float:
    """Largest step [s] for which classical RK4 is stable for every eigenvalue ``lam`` [1/s]."""
    lam = np.asarray(lam)
    lam = lam[np.abs(lam) > 0]
    if not len(lam):
        return math.inf

    def ok(h: float) -> bool:
        z = lam * h
        return bool(np.all(np.abs(1 + z + z**2 / 2 + z**3 / 6 + z**4 / 24) <= 1 + 1e-12))

    hi = 3.0 / float(np.max(np.abs(lam)))
    lo = 0.0
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if ok(mid) else (lo, mid)
    return lo


def linear_dt_limit(chain: Chain, theta: np.ndarray, speed: float, k: int = 12) -> float:
    """RK4 stability limit [s] of the chain linearised about ``theta`` at tow speed ``speed`` [m/s],
    from its ``k`` largest eigenvalues (ARPACK); falls back to the dense spectrum."""
    a = K.linear_system(theta, float(speed), 0.0, chain.seg, chain.body, chain.env, 1e-6)
    try:
        from scipy.sparse.linalg import eigs

        lam = eigs(a, k=min(k, a.shape[0] - 2), which="LM", return_eigenvectors=False,
                   tol=1e-6)
    except Exception:  # ARPACK did not converge: the dense spectrum is cheap at this size
        lam = np.linalg.eigvals(a)
    return rk4_limit(lam)


def choose_dt(cfg: Config, chain: Chain, st_tension: np.ndarray, speed: float,
              theta: np.ndarray | None = None, base_speed: float | None = None
              ) -> tuple[float, float]:
    """(dt [s] used, estimated stability limit [s]).

    With ``run.dt = "auto"`` the limit is the RK4 stability limit of the chain linearised about its
    steady state (exact for small motions; :func:`stable_dt`'s closed-form estimate when ``theta``
    is not given; ``speed`` [m/s] is the speed through the water, ``base_speed`` the tow point's
    ground speed, default ``speed``), and the step is ``DT_SAFETY`` of it, at most 0.01 s,
    rounded down to a divisor of the output/IMU sampling interval.
    """
    limit = stable_dt(chain, st_tension, speed)
    if theta is not None:
        limit = linear_dt_limit(chain, theta, speed if base_speed is None else base_speed)
    dt_cfg = cfg["run.dt"]
    if dt_cfg == "auto":
        dt = min(0.01, DT_SAFETY * limit)
        # a divisor of the IMU/output sampling interval keeps samples on steps
        rate = max(cfg["run.output_rate"], cfg["run.imu_rate"])
        n_sub = max(1, math.ceil(1.0 / (rate * dt) - 1e-9))
        dt = 1.0 / (rate * n_sub) if rate * dt <= 1.0 else dt
        return dt, limit
    return float(dt_cfg), limit


# ------------------------------------------------------------------------------------------------
# the run
# ------------------------------------------------------------------------------------------------
def run_in_chunks(
    nrec: int,
    rec_every: int,
    advance: Callable[[int, int], int],
    blew_up: Callable[[int], None],
    progress: Callable[[float], None] | None = None,
) -> float:
    """Drive a recorded integration in at most 20 chunks (progress between them).

    ``advance(r0, r1)`` integrates from record ``r0`` to record ``r1`` (steps ``r0·rec_every`` …
    ``r1·rec_every``), carries its own state on, and returns the step within the chunk at which the
    solution blew up, or −1; ``blew_up(step)`` is then called with the run's step index (it raises).
    Returns the wall time [s] spent in ``advance``.
    """
    n_chunks = max(1, min(20, nrec - 1))
    per = math.ceil((nrec - 1) / n_chunks)
    r0 = 0
    wall = 0.0
    while r0 < nrec - 1:
        r1 = min(nrec - 1, r0 + per)
        tw = time.perf_counter()
        bad = advance(r0, r1)
        wall += time.perf_counter() - tw
        if bad >= 0:
            blew_up(r0 * rec_every + bad)
        r0 = r1
        if progress is not None:
            progress(r0 / (nrec - 1))
    return wall


def simulate(
    config: Config | str | dict,
    *,
    tow_motion: TowMotion | None = None,
    progress: Callable[[float], None] | None = None,
) -> SimResult:
    """Run the simulator from the steady state.

    Parameters
    ----------
    config
        A :class:`Config` (or anything :func:`load_config` takes). ``tow.mode = "glider"`` runs the
        wave-glider model (:mod:`towsim.glider`).
    tow_motion
        A measured tow-point heave [m] / speed [m/s] series that replaces ``tow.*`` heave (the run
        then spans the series, or ``run.duration`` if shorter).
    progress
        Called with the completed fraction (0–1) during the run.

    Returns
    -------
    SimResult
        Streams (SI, radians, time from 0 s), summary, effective config, starting steady state.

    Raises
    ------
    ConfigError
        Bad configuration or tow motion; :class:`SimulationError` if the run blows up (the message
        names the parameter to change).
    """
    cfg = config if isinstance(config, Config) else load_config(config)
    if cfg["tow.mode"] == "glider":
        from . import glider  # the wave-glider model (its own module)

        if tow_motion is not None:
            raise ConfigError("tow motion: a measured tow-point series drives the tow point "
                              "directly; it cannot be combined with tow.mode = 'glider' (use "
                              "sea.heave_file for a measured sea)")

        return glider.simulate_glider(cfg, progress=progress)
    _warm_up()
    chain = build_chain(cfg)
    duration = cfg["run.duration"]
    if tow_motion is not None:
        duration = min(duration, float(tow_motion.t[-1] - tow_motion.t[0]))
        u0 = float(tow_motion.speed[0]) if tow_motion.speed is not None else cfg["tow.speed"]
    else:
        u0 = cfg["tow.speed"]
    t_wall0 = time.perf_counter()
    theta0, f0, res, it = solve_chain(chain, u0 - cfg["environment.current"] + chain.env[0])
    st_wall = time.perf_counter() - t_wall0
    st = steady_result(chain, theta0, f0, u0 - cfg["environment.current"], res, it, st_wall)
    t_dt = time.perf_counter()
    dt, limit = choose_dt(cfg, chain, st.tension, u0 - cfg["environment.current"], theta0,
                          base_speed=u0)
    dt_wall = time.perf_counter() - t_dt
    nsteps = max(1, round(duration / dt))
    rate = max(cfg["run.output_rate"], cfg["run.imu_rate"])
    rec_every = max(1, math.floor(1.0 / (rate * dt) + 1e-9))
    nsteps = int(math.ceil(nsteps / rec_every) * rec_every)
    tgrid = np.arange(2 * nsteps + 1) * (0.5 * dt)
    kin = tow_kinematics(cfg, tgrid, tow_motion)
    bv = np.ascontiguousarray(np.vstack([kin["vx"], kin["vz"]]))
    ba = np.ascontiguousarray(np.vstack([kin["ax"], kin["az"]]))
    n = chain.n
    nrec = nsteps // rec_every + 1
    rec_th = np.empty((nrec, n))
    rec_om = np.empty((nrec, n))
    rec_al = np.empty((nrec, n))
    rec_f = np.empty((nrec, 2))
    max_rate = cfg["run.max_step_growth"]
    # warm the integrator (load from the numba cache) outside the timed region
    K.integrate_prescribed(
        theta0,
        np.zeros(n),
        chain.seg,
        chain.body,
        chain.env,
        dt,
        0,
        1,
        bv[:, :1],
        ba[:, :1],
        max_rate,
        rec_th[:1],
        rec_om[:1],
        rec_al[:1],
        rec_f[:1],
    )
    state = [theta0.copy(), np.zeros(n)]

    def advance(r0: int, r1: int) -> int:
        k0, k1 = r0 * rec_every, r1 * rec_every
        bad = K.integrate_prescribed(
            state[0], state[1], chain.seg, chain.body, chain.env, dt, k1 - k0, rec_every,
            bv[:, 2 * k0 : 2 * k1 + 1], ba[:, 2 * k0 : 2 * k1 + 1], max_rate,
            rec_th[r0 : r1 + 1], rec_om[r0 : r1 + 1], rec_al[r0 : r1 + 1], rec_f[r0 : r1 + 1],
        )
        state[:] = [rec_th[r1].copy(), rec_om[r1].copy()]
        return bad

    def blew_up(step: int) -> None:
        raise SimulationError(
            f"run blew up at t = {step * dt:.3g} s: run.dt = {dt:g} s is more than this "
            f"configuration can hold (estimated limit {limit:.3g} s); set run.dt below "
            f"{0.5 * limit:.3g} s or "
            "'auto', or lengthen vertical_cable.segment_length / wave_section.segment_length"
        )

    wall = run_in_chunks(nrec, rec_every, advance, blew_up, progress)
    t_rec = np.arange(nrec) * (rec_every * dt)
    kin_rec = {k: v[:: 2 * rec_every][:nrec] for k, v in kin.items()}
    streams = build_streams(cfg, chain, t_rec, rec_th, rec_om, rec_al, rec_f, kin_rec)
    summary = summarise(cfg, streams, st)
    summary.update(
        dt_s=dt,
        dt_limit_s=limit,
        n_segments=n,
        steps=nsteps,
        wall_time_s=wall,
        sim_time_s=float(t_rec[-1]),
        real_time_factor=float(t_rec[-1] / max(wall, 1e-12)),
        steady_wall_time_s=st_wall,
        dt_selection_time_s=dt_wall,
    )
    return SimResult(streams, summary, cfg, st, {"tow_motion": tow_motion is not None})


# ------------------------------------------------------------------------------------------------
# streams
# ------------------------------------------------------------------------------------------------
def chain_kinematics(
    chain: Chain, th: np.ndarray, om: np.ndarray, al: np.ndarray, kin: dict[str, np.ndarray]
) -> dict[str, np.ndarray]:
    """Absolute hinge positions, velocities and accelerations (T, N+1) from recorded angles."""
    l = chain.lengths
    c, s = np.cos(th), np.sin(th)

    def cum(a: np.ndarray, base: np.ndarray) -> np.ndarray:
        return np.concatenate([base[:, None], base[:, None] + np.cumsum(a, axis=1)], axis=1)

    x = cum(l * c, kin["x"])
    z = cum(l * s, kin["z"])
    vx = cum(-l * om * s, kin["vx"])
    vz = cum(l * om * c, kin["vz"])
    ax = cum(l * (-al * s - om**2 * c), kin["ax"])
    az = cum(l * (al * c - om**2 * s), kin["az"])
    return {"x": x, "z": z, "vx": vx, "vz": vz, "ax": ax, "az": az}


def point_on_segment(
    ck: dict[str, np.ndarray], th: np.ndarray, om: np.ndarray, al: np.ndarray, i: int, s_: float
) -> dict[str, np.ndarray]:
    """Kinematics of the point at distance ``s_`` [m] along segment ``i``."""
    c, s = np.cos(th[:, i]), np.sin(th[:, i])
    w, a = om[:, i], al[:, i]
    return {
        "x": ck["x"][:, i] + s_ * c,
        "z": ck["z"][:, i] + s_ * s,
        "vx": ck["vx"][:, i] - s_ * w * s,
        "vz": ck["vz"][:, i] + s_ * w * c,
        "ax": ck["ax"][:, i] + s_ * (-a * s - w * w * c),
        "az": ck["az"][:, i] + s_ * (a * c - w * w * s),
    }


POS_UNITS = {
    "x": "m",
    "z": "m",
    "vx": "m/s",
    "vz": "m/s",
    "ax": "m/s^2",
    "az": "m/s^2",
    "pitch": "rad",
    "speed": "m/s",
}


def _resample(
    t_src: np.ndarray, cols: dict[str, np.ndarray], rate: float, t_end: float
) -> dict[str, np.ndarray]:
    n_out = math.floor(t_end * rate + 1e-9) + 1
    t_out = np.arange(n_out) / rate
    step = (t_src[1] - t_src[0]) if len(t_src) > 1 else 1.0
    ratio = 1.0 / (rate * step)
    out: dict[str, np.ndarray] = {"t": t_out}
    if abs(ratio - round(ratio)) < 1e-9 and round(ratio) >= 1:
        k = round(ratio)
        for name, v in cols.items():
            out[name] = np.ascontiguousarray(v[::k][:n_out])
    else:
        for name, v in cols.items():
            out[name] = np.interp(t_out, t_src, v)
    return out


def body_stream(p: dict[str, np.ndarray], pitch: np.ndarray) -> dict[str, np.ndarray]:
    """The standard columns of a body stream (x, z, vx, vz, ax, az, pitch, speed = horizontal)."""
    return {
        "x": p["x"],
        "z": p["z"],
        "vx": p["vx"],
        "vz": p["vz"],
        "ax": p["ax"],
        "az": p["az"],
        "pitch": pitch,
        "speed": p["vx"],
    }


def build_streams(
    cfg: Config,
    chain: Chain,
    t: np.ndarray,
    th: np.ndarray,
    om: np.ndarray,
    al: np.ndarray,
    force: np.ndarray,
    kin: dict[str, np.ndarray],
    tow_pitch: np.ndarray | None = None,
) -> Streams:
    """Turn recorded chain states (times ``t`` [s]) into the RUN's streams (SI units, radians)."""
    ck = chain_kinematics(chain, th, om, al, kin)
    b = chain.body_index
    t_end = float(t[-1])
    out_rate = cfg["run.output_rate"]
    tow = {k: kin[k] for k in ("x", "z", "vx", "vz", "ax", "az")}
    tp = body_stream(tow, np.zeros_like(t) if tow_pitch is None else tow_pitch)
    fish = {k: ck[k][:, chain.fish_node] for k in ("x", "z", "vx", "vz", "ax", "az")}
    fish_pitch = pitch_of(th[:, min(chain.fish_node, b)])
    body_c = point_on_segment(ck, th, om, al, b, 0.5 * chain.lengths[b])
    bp = pitch_of(th[:, b])
    streams: Streams = {}
    streams["tow_point"] = (_resample(t, tp, out_rate, t_end), dict(POS_UNITS))
    streams["lead_fish"] = (
        _resample(t, body_stream(fish, fish_pitch), out_rate, t_end),
        dict(POS_UNITS),
    )
    streams["towed_body"] = (
        _resample(t, body_stream(body_c, bp), out_rate, t_end),
        dict(POS_UNITS),
    )
    tens = {
        "tow_tension": np.hypot(force[:, 0], force[:, 1]),
        "tow_force_x": -force[:, 0],
        "tow_force_z": -force[:, 1],
    }
    streams["tension"] = (
        _resample(t, tens, out_rate, t_end),
        {"tow_tension": "N", "tow_force_x": "N", "tow_force_z": "N"},
    )
    imu_cols = imu_frd(body_c["ax"], body_c["az"], bp, om[:, b], cfg["environment.gravity"])
    imu = _resample(t, imu_cols, cfg["run.imu_rate"], t_end)
    imu.update(imu_frd_noise(imu, cfg))
    streams["imu"] = (
        imu,
        {
            "gyro_x": "rad/s",
            "gyro_y": "rad/s",
            "gyro_z": "rad/s",
            "accel_x": "m/s^2",
            "accel_y": "m/s^2",
            "accel_z": "m/s^2",
        },
    )
    # shape snapshots
    every = cfg["run.shape_interval"]
    n_snap = math.floor(t_end / every + 1e-9) + 1
    ts = np.arange(n_snap) * every
    idx = np.clip(np.searchsorted(t, ts - 1e-9), 0, len(t) - 1)
    nn = chain.n + 1
    streams["shape"] = (
        {
            "t": np.repeat(t[idx], nn),
            "node": np.tile(np.arange(nn), n_snap),
            "x": ck["x"][idx].ravel(),
            "z": ck["z"][idx].ravel(),
        },
        {"node": "-", "x": "m", "z": "m"},
    )
    return streams


def imu_frd_noise(imu: dict[str, np.ndarray], cfg: Config) -> dict[str, np.ndarray]:
    """Add the configured white noise and constant biases (seeded by ``run.seed``) to the IMU."""
    rng = np.random.default_rng(cfg["run.seed"] + 7919)
    n = len(imu["t"])
    out = {}
    for axis in ("x", "y", "z"):
        gk, ak = f"gyro_{axis}", f"accel_{axis}"
        out[gk] = (
            imu[gk]
            + rng.normal(0, 1) * cfg["imu.gyro_bias"]
            + rng.normal(0, 1, n) * cfg["imu.gyro_noise"]
        )
        out[ak] = (
            imu[ak]
            + rng.normal(0, 1) * cfg["imu.accel_bias"]
            + rng.normal(0, 1, n) * cfg["imu.accel_noise"]
        )
    return out


def summarise(cfg: Config, streams: Streams, st: SteadyResult) -> dict[str, Any]:
    """Mean depth, layback and tension over ``t ≥ run.analysis_start`` (all if shorter)."""
    tp = streams["tow_point"][0]
    tb = streams["towed_body"][0]
    te = streams["tension"][0]
    t = tp["t"]
    t0 = cfg["run.analysis_start"]
    sel = t >= t0 if t[-1] > t0 else np.ones_like(t, dtype=bool)
    return {
        "terminal_depth_m": float(np.mean(tp["z"][sel] - tb["z"][sel])),
        "layback_m": float(np.mean(tp["x"][sel] - tb["x"][sel])),
        "tow_tension_n": float(np.mean(te["tow_tension"][sel])),
        "analysis_window_s": [float(t[sel][0]), float(t[sel][-1])],
        "steady": st.to_dict(),
    }
