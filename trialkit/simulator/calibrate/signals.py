"""Signal helpers of calibration: resampling onto a grid, band-pass, vertical acceleration, heave."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt
import scipy.signal

from ...errors import ConfigError
from ...units import G0
from .errors import CalibrationError

FloatArray = npt.NDArray[np.float64]

DEFAULT_HIGHPASS_HZ = 0.04
"""High-pass corner [Hz] of the acceleration → heave double integration (25 s period)."""


def resample(t: npt.ArrayLike, x: npt.ArrayLike, grid: FloatArray) -> FloatArray:
    """Values of an irregularly sampled record on a uniform ``grid`` [s], anti-aliased.

    Each grid point takes the mean of the samples within ±Δt/2 (Δt the grid spacing), which is an
    anti-alias boxcar when the record is faster than the grid; points with no sample (a dropout, a
    slower record) are linearly interpolated. Outside the record the end values are held.

    Parameters
    ----------
    t
        Sample times [s] (any order; non-finite samples are dropped).
    x
        Sample values (any unit; the result is in the same unit).
    grid
        Uniform times [s] to resample onto.

    Returns
    -------
    numpy.ndarray
        ``x`` on ``grid`` (all NaN when the record has no finite sample).
    """
    ts: FloatArray = np.asarray(t, dtype=np.float64)
    xs: FloatArray = np.asarray(x, dtype=np.float64)
    ok = np.isfinite(ts) & np.isfinite(xs)
    ts, xs = ts[ok], xs[ok]
    if len(ts) == 0:
        return np.full(len(grid), np.nan)
    order = np.argsort(ts, kind="stable")
    ts, xs = ts[order], xs[order]
    dt = float(grid[1] - grid[0]) if len(grid) > 1 else 1.0
    edges = np.concatenate([grid - dt / 2, [grid[-1] + dt / 2]])
    idx = np.searchsorted(ts, edges)
    cs = np.concatenate([[0.0], np.cumsum(xs)])
    n = np.diff(idx)
    sums = cs[idx[1:]] - cs[idx[:-1]]
    out = np.interp(grid, ts, xs)
    has = n > 0
    out[has] = sums[has] / n[has]
    return out


def uniform_grid(t0: float, t1: float, fs: float) -> FloatArray:
    """Uniform times from ``t0`` to ``t1`` (inclusive of t0, and of t1 when it falls on the grid).

    Parameters
    ----------
    t0, t1
        First and last time [s].
    fs
        Rate [Hz].
    """
    n = math.floor((t1 - t0) * fs + 1e-9) + 1
    return t0 + np.arange(n) / fs


def _integrate(a_in: npt.ArrayLike, fs: float, order: int, f_highpass: float, what: str,
               low: FloatArray | None = None) -> FloatArray:
    """``order``-fold integral of an acceleration in the frequency domain, high-passed (see below).

    With ``low`` (the same quantity measured directly, e.g. a GPS velocity), its complement (the
    part the high-pass takes away) is added: a complementary filter, crossing over at
    ``f_highpass``; the result then keeps ``low``'s mean.
    """
    a = np.asarray(a_in, dtype=np.float64)
    n = len(a)
    if n < 8:
        raise CalibrationError(f"acceleration record of {n} samples is too short to integrate")
    if f_highpass <= 0:
        raise ConfigError(f"{what} high-pass [Hz] = {f_highpass}: expected a number > 0")
    a = scipy.signal.detrend(a, type="linear")
    nfft = 1 << math.ceil(math.log2(2 * n))
    spec = np.fft.rfft(a, nfft)
    f = np.fft.rfftfreq(nfft, 1.0 / fs)
    w = np.zeros_like(f)
    f1 = 0.5 * f_highpass
    full = f >= f_highpass
    ramp = (f >= f1) & ~full
    w[full] = 1.0
    w[ramp] = 0.5 * (1.0 - np.cos(np.pi * (f[ramp] - f1) / (f_highpass - f1)))
    out = np.zeros_like(spec)
    pos = f > 0
    out[pos] = spec[pos] * w[pos] / (2j * np.pi * f[pos]) ** order
    x = np.fft.irfft(out, nfft)[:n]
    x = x - x.mean()
    if low is not None:
        lo = np.asarray(low, dtype=np.float64)
        trend = scipy.signal.detrend(lo, type="linear")
        ls = np.fft.rfft(trend, nfft) * (1.0 - w)
        x = x + np.fft.irfft(ls, nfft)[:n] + (lo - trend)
        x = x - x.mean() + lo.mean()
    return np.asarray(x, dtype=np.float64)


def heave_from_acceleration(
    a_up: npt.ArrayLike, fs: float, *, f_highpass: float = DEFAULT_HIGHPASS_HZ
) -> FloatArray:
    """Heave [m] from vertical acceleration [m/s², up]: double integration in the frequency domain.

    Parameters
    ----------
    a_up
        Evenly sampled vertical acceleration [m/s²], positive up (gravity removed or not: the mean
        is discarded).
    fs
        Sample rate [Hz].
    f_highpass
        High-pass corner [Hz]. The integrator −1/(2πf)² is applied in full above ``f_highpass``,
        rolled off with a half-cosine between ``f_highpass/2`` and ``f_highpass``, and is zero
        below, as in wave-buoy processing (Tucker & Pitt 2001, §6): below the wave band a double
        integral only amplifies bias, drift and tilt errors.

    Returns
    -------
    numpy.ndarray
        Heave [m] (zero mean), same length as ``a_up``.

    Notes
    -----
    The record is linearly detrended and padded to twice its length with zeros before the FFT, so
    the circular wrap-around of the integral does not reach into the record.
    """
    return _integrate(a_up, fs, 2, f_highpass, "heave")


def surge_from_acceleration(
    a_along: npt.ArrayLike, fs: float, *, f_highpass: float = DEFAULT_HIGHPASS_HZ,
    gps: npt.ArrayLike | None = None,
) -> FloatArray:
    """Along-track velocity [m/s] from along-track acceleration [m/s²], and a GPS velocity.

    The same frequency-domain integrator and high-pass as :func:`heave_from_acceleration`
    (1/(i·2πf) instead of −1/(2πf)²) gives the wave-band part of the tow point's velocity. With
    ``gps``, the part below the high-pass comes from it (a complementary filter crossing over at
    ``f_highpass``): a wave glider's speed swings with the wave groups over tens of seconds, which
    its float's GPS sees and an integrated accelerometer cannot.

    Parameters
    ----------
    a_along
        Evenly sampled horizontal acceleration along the track [m/s²], forward positive.
    fs
        Sample rate [Hz].
    f_highpass
        High-pass (crossover) corner [Hz] (as :func:`heave_from_acceleration`).
    gps
        Along-track velocity over ground [m/s] on the same samples (signed), or ``None``.

    Returns
    -------
    numpy.ndarray
        Velocity [m/s], same length as ``a_along``: zero mean without ``gps``, ``gps``'s mean with.
    """
    low = None if gps is None else np.asarray(gps, dtype=np.float64)
    return _integrate(a_along, fs, 1, f_highpass, "surge", low)


def _level_specific_force(fx_in: npt.ArrayLike, fy_in: npt.ArrayLike, fz_in: npt.ArrayLike,
                          pitch: npt.ArrayLike, roll: npt.ArrayLike
                          ) -> tuple[FloatArray, FloatArray]:
    """A body-frame (FRD) specific force [m/s²] in the level frame: (forward, up) components.

    The first and (negated) third rows of the body-to-level rotation for pitch θ and roll φ.
    """
    th = np.asarray(pitch, dtype=np.float64)
    ph = np.asarray(roll, dtype=np.float64)
    fx = np.asarray(fx_in, dtype=np.float64)
    fy = np.asarray(fy_in, dtype=np.float64)
    fz = np.asarray(fz_in, dtype=np.float64)
    fwd = np.cos(th) * fx + np.sin(th) * np.sin(ph) * fy + np.sin(th) * np.cos(ph) * fz
    up = np.sin(th) * fx - np.sin(ph) * np.cos(th) * fy - np.cos(ph) * np.cos(th) * fz
    return np.asarray(fwd, dtype=np.float64), np.asarray(up, dtype=np.float64)


def along_track_acceleration(
    accel_x: npt.ArrayLike,
    accel_z: npt.ArrayLike,
    pitch: npt.ArrayLike | float = 0.0,
    *,
    accel_y: npt.ArrayLike | float = 0.0,
    roll: npt.ArrayLike | float = 0.0,
) -> FloatArray:
    """Horizontal acceleration along the heading [m/s²] from a body-frame (FRD) specific force.

    a_fwd = cosθ·f_x + sinθ·sinφ·f_y + sinθ·cosφ·f_z (the first row of the body-to-level
    rotation; gravity has no horizontal part), with pitch θ and roll φ; a level IMU at rest gives 0.

    Parameters
    ----------
    accel_x, accel_z
        Specific force along the body's forward and down axes [m/s²].
    pitch
        Pitch θ [rad], nose up positive.
    accel_y
        Specific force along the body's right axis [m/s²].
    roll
        Roll φ [rad], starboard down positive.
    """
    return _level_specific_force(accel_x, accel_y, accel_z, pitch, roll)[0]


def vertical_acceleration(
    accel_x: npt.ArrayLike,
    accel_z: npt.ArrayLike,
    pitch: npt.ArrayLike | float = 0.0,
    *,
    accel_y: npt.ArrayLike | float = 0.0,
    roll: npt.ArrayLike | float = 0.0,
    g: float = G0,
) -> FloatArray:
    """Upward acceleration [m/s²] from a body-frame (forward-right-down) specific force.

    a_up = sinθ·f_x − sinφ·cosθ·f_y − cosφ·cosθ·f_z − g, with pitch θ and roll φ; at rest a
    level IMU reads f_z = −g and this gives 0.

    Parameters
    ----------
    accel_x, accel_z
        Specific force along the body's forward and down axes [m/s²].
    pitch
        Pitch θ [rad], nose up positive.
    accel_y
        Specific force along the body's right axis [m/s²].
    roll
        Roll φ [rad], starboard down positive.
    g
        Gravitational acceleration [m/s²].
    """
    return _level_specific_force(accel_x, accel_y, accel_z, pitch, roll)[1] - g


def bandpass(x: FloatArray, fs: float, band: tuple[float, float]) -> FloatArray:
    """Zero-phase (forward-backward) 4th-order Butterworth band-pass: no lag.

    Parameters
    ----------
    x
        Evenly sampled record (any unit).
    fs
        Sample rate [Hz].
    band
        Pass band ``(lo, hi)`` [Hz]; ``hi`` is capped at 0.45·fs.
    """
    lo, hi = band
    hi = min(hi, 0.45 * fs)
    sos = scipy.signal.butter(4, [lo, hi], btype="bandpass", fs=fs, output="sos")
    return np.asarray(scipy.signal.sosfiltfilt(sos, np.asarray(x, dtype=np.float64)))


__all__ = [
    "DEFAULT_HIGHPASS_HZ",
    "along_track_acceleration",
    "bandpass",
    "heave_from_acceleration",
    "resample",
    "surge_from_acceleration",
    "uniform_grid",
    "vertical_acceleration",
]
