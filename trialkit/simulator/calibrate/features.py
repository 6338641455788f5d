"""What the objective compares: the excited band, the features of a record, their rows.

One segment as calibration sees it (:class:`SegmentData`, made by :func:`segment_data`): the drive
(the glider's measured tow-point motion, :func:`make_drive`), the towed body's measured records on
the glider's clock (pitch, vertical acceleration, and depth, lead-fish depth and tension where
logged), the excited band (:func:`excited_band`), the measured :class:`Features` and the PSD bands
its rows average over. A simulated response over the same segment gives its own features
(:func:`simulated_features`), computed exactly as the measured ones; :func:`segment_rows` compares
the two target by target (:data:`~trialkit.simulator.calibrate.residuals.TARGETS`) and
:func:`segment_noise` gives every row's standard error from the data
(:mod:`~trialkit.simulator.calibrate.residuals`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
import numpy.typing as npt

from ... import spectral
from ...errors import InputError
from .errors import CalibrationError
from .model import Drive, Response
from .noise import hydrostatic_depth
from .records import BodyRecord, ChannelRecord, GliderRecord
from .residuals import (
    DEFAULT_WEIGHTS,
    TARGETS,
    NoiseOptions,
    SegmentNoise,
    Series,
    TargetRows,
    psd_groups,
    psd_rows,
)
from .residuals import segment_noise as _segment_noise
from .signals import (
    DEFAULT_HIGHPASS_HZ,
    heave_from_acceleration,
    resample,
    surge_from_acceleration,
    uniform_grid,
)

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

DEFAULT_SPINUP_S = 120.0
"""Simulated time [s] before the segment, so the comparison sees no start-up transient.

The towed system's slowest motions (the body's slow pitch and the cable's pendulum, periods of
30–60 s, most of the body's pitch variance) take about two minutes to forget the steady start, and
through the drag they set the wave-band response: on the bundled sample, driven by the
reconstructed tow-point motion, 20 s of spin-up left the compared pitch-spectrum bins 0.6–3 dB low,
120 s within 0.4 dB (benchmarks/RESULTS.md, "The tow point's surge in the drive")."""
MIN_SPINUP_S = 20.0
"""The shortest spin-up [s]: a segment with less record before it gets the record mirrored in time
to reach this (a simulator RUN that starts from its steady state is then simulated from the same
start, as it was made); with more, up to :data:`DEFAULT_SPINUP_S` of the record itself."""
DEFAULT_FS_HZ = 10.0
"""Rate [Hz] onto which measured and simulated responses are resampled for comparison."""
DEFAULT_BAND_DB = 20.0
"""The excited band: where the input's PSD is within this many dB of its peak."""
SNR_MIN_DB = 6.0
"""PSD bins of the excited band are compared only where the measured PSD is this far above the
sensor's noise floor; a segment whose glider acceleration does not stand this far above its own
floor has no excitation."""
SHORT_RECORD_S = 240.0
"""Records up to this long [s] use Welch windows of a third of their length (5 windows at 50 %
overlap); longer ones the spectral module's default (≥ 8 windows)."""


# -------------------------------------------------------------------------------------------------
# The drive
# -------------------------------------------------------------------------------------------------
def make_drive(
    glider: GliderRecord,
    t0: float,
    t1: float,
    *,
    spinup_s: float = DEFAULT_SPINUP_S,
    fs: float = DEFAULT_FS_HZ,
    f_highpass: float = DEFAULT_HIGHPASS_HZ,
) -> Drive:
    """The drive of one segment: tow-point heave, mean speed and surge, and a spin-up before it.

    Heave comes from the glider's depth record when it has one, else from its vertical
    acceleration (:func:`~trialkit.simulator.calibrate.signals.heave_from_acceleration`, over a
    margin beyond the segment so the FFT's ends do not reach it). Surge (the tow point's velocity
    about the mean speed over ground: a wave glider's submerged glider surges by more than its
    mean speed, backwards at times) comes from the tow point's own velocity record (a RUN's),
    else from its along-track acceleration, integrated the same way
    (:func:`~trialkit.simulator.calibrate.signals.surge_from_acceleration`). The spin-up is the
    record before ``t0``, up to ``spinup_s``; with less than :data:`MIN_SPINUP_S` before it, the
    record mirrored in time makes it up to that. The heave and surge are ramped in over its first
    half.

    Parameters
    ----------
    glider
        The glider's record.
    t0, t1
        The segment [s] on the glider's clock.
    spinup_s
        Longest simulated time [s] before the segment (see above).
    fs
        Rate [Hz] of the drive.
    f_highpass
        High-pass corner [Hz] of the heave integration.

    Raises
    ------
    InputError
        No speed sample within the segment.
    """
    t_src = glider.t_acc if glider.t_depth is None else glider.t_depth
    have0 = float(t_src[0])
    before = max(0.0, min(spinup_s, t0 - have0))
    grid = uniform_grid(t0 - before, t1, fs)
    # the record before t0 as far as it goes (up to spinup_s); only a record with less than
    # MIN_SPINUP_S before t0 is mirrored in time to reach that, at most once its own length
    spinup_s = max(before, min(spinup_s, MIN_SPINUP_S))
    spinup_s = before + min(spinup_s - before, float(grid[-1] - grid[0]))

    def integrated(a: FloatArray, integrate: Callable[..., FloatArray], f_c: float,
                   **extra: Callable[[FloatArray], FloatArray]) -> FloatArray:
        # integrate over a margin beyond the segment so the FFT's ends do not reach it
        margin = 2.0 / f_c
        lo = max(float(glider.t_acc[0]), t0 - before - margin)
        hi = min(float(glider.t_acc[-1]), t1 + margin)
        big = uniform_grid(lo, hi, fs)
        more = {k: fn(big) for k, fn in extra.items()}
        x = integrate(resample(glider.t_acc, a, big), fs, f_highpass=f_c, **more)
        return np.asarray(np.interp(grid, big, x), dtype=np.float64)

    speed: float | None = None
    along: Callable[[FloatArray], FloatArray] | None = None
    if glider.t_gps is not None and glider.gps_north is not None and glider.gps_east is not None:
        tg, vn, ve = glider.t_gps, glider.gps_north, glider.gps_east
        m_g = (tg >= t0) & (tg <= t1) & np.isfinite(vn) & np.isfinite(ve)
        if np.any(m_g):
            heading = np.array([np.mean(vn[m_g]), np.mean(ve[m_g])])
            if np.hypot(*heading) > 0:
                heading /= np.hypot(*heading)
                v_along = vn * heading[0] + ve * heading[1]
                speed = float(np.mean(v_along[m_g]))

                def along(times: FloatArray) -> FloatArray:
                    return resample(tg, v_along, times)

    if glider.heave is not None:
        assert glider.t_depth is not None
        hv = resample(glider.t_depth, glider.heave, grid)
        hv = hv - hv.mean()
    else:
        hv = integrated(glider.a_up, heave_from_acceleration, f_highpass)
    if glider.velocity is not None:
        assert glider.t_velocity is not None
        su: FloatArray | None = resample(glider.t_velocity, glider.velocity, grid)
    elif glider.a_along is not None:
        f_c = min(f_highpass, DEFAULT_HIGHPASS_HZ)
        su = (integrated(glider.a_along, surge_from_acceleration, f_c) if along is None
              else integrated(glider.a_along, surge_from_acceleration, f_c, gps=along))
    else:
        su = None
    missing = spinup_s - before
    if missing > 1.0 / fs:
        m = round(missing * fs)
        m = min(m, len(hv) - 1)
        hv = np.concatenate([hv[1 : m + 1][::-1], hv])
        if su is not None:
            su = np.concatenate([su[1 : m + 1][::-1], su])
    n = len(hv)
    t = np.arange(n) / fs
    ramp_n = max(1, int(0.5 * spinup_s * fs))
    w = np.ones(n)
    w[:ramp_n] = 0.5 * (1 - np.cos(np.pi * np.arange(ramp_n) / ramp_n))
    if speed is None:
        m_sp = (glider.t_speed >= t0) & (glider.t_speed <= t1)
        if not np.any(m_sp):
            raise InputError(None, "speed telemetry",
                             f"no speed sample within {t0:.3f}..{t1:.3f} s")
        speed = float(np.nanmean(glider.speed[m_sp]))
    if su is not None:
        # a velocity record (a RUN's, or the GPS joined to the accelerometer) keeps its own slow
        # part over the spin-up: the surge is its departure from the segment's mean speed
        su = su - (speed if (glider.velocity is not None or along is not None) else su.mean())
    tow_depth = None
    if glider.tow_depth is not None and glider.t_depth is not None:
        # over the window whose mean the heave leaves out, so the simulated tow point's mean
        # depth over it is the logged one
        m_d = ((glider.t_depth >= grid[0]) & (glider.t_depth <= t1)
               & np.isfinite(glider.tow_depth))
        if np.any(m_d):
            tow_depth = float(np.mean(glider.tow_depth[m_d]))
    return Drive(t, hv * w, speed, t0 - spinup_s, spinup_s, t1 - t0,
                 None if su is None else su * w, tow_depth)


# -------------------------------------------------------------------------------------------------
# Band and features
# -------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Features:
    """What the objective compares over one window (measured or simulated).

    ``f`` [Hz] and the PSDs of pitch (of the pitch rate [(rad/s)²/Hz] when ``from_rate``: the
    gyro's, see :mod:`~trialkit.simulator.calibrate.residuals`) [rad²/Hz] and vertical
    acceleration [(m/s²)²/Hz] over the excited band only; mean pitch [rad], pitch variance
    [rad²], dominant pitch frequency [Hz] (of the angle);
    the mean depths of the towed body and the lead fish [m, positive down] and the mean tow
    tension [N] where the record has them (``None`` otherwise).

    A measured record also carries its sensor-noise floors (``pitch_floor`` [rad²/Hz],
    ``accel_floor`` [(m/s²)²/Hz]: the median PSD level from max(2·f_max, 1 Hz) to 1.5 Hz above
    it, where the towed body has no response left) and the masks of the band's bins that are at
    least :data:`SNR_MIN_DB` above them and within ``band_db`` (20 dB) of that output's own peak:
    only those bins are compared, and the floor is added to the simulated (noise-free) PSD, so
    that bins where a sensor (or an attitude filter, whose error is not white) sees only its own
    noise do not steer the fit.

    Attributes
    ----------
    f
        Frequencies [Hz] of the PSD bins in the excited band.
    pitch_psd
        Pitch PSD at ``f`` [rad²/Hz] (a simulation's with the measured ``pitch_floor`` added).
    accel_psd
        Vertical-acceleration PSD at ``f`` [(m/s²)²/Hz] (a simulation's with ``accel_floor`` added).
    pitch_mean
        Mean pitch over the window [rad].
    pitch_variance
        Pitch variance [rad²]: ∑P·Δf of the pitch PSD over f > 0 (the 0 Hz bin left out).
    dominant_frequency
        Frequency of the pitch PSD's peak within the band [Hz].
    df
        The PSDs' bin spacing [Hz].
    pitch_floor, accel_floor
        The measured sensor-noise floors [rad²/Hz], [(m/s²)²/Hz]; 0 for a simulated record.
    pitch_mask, accel_mask
        The measured bins of ``f`` that are compared (above the floor by :data:`SNR_MIN_DB`,
        within ``band_db`` of the peak); ``None`` for a simulated record.
    """

    f: FloatArray
    pitch_psd: FloatArray
    accel_psd: FloatArray
    pitch_mean: float
    pitch_variance: float
    dominant_frequency: float
    df: float
    pitch_floor: float = 0.0
    accel_floor: float = 0.0
    pitch_mask: npt.NDArray[np.bool_] | None = None
    accel_mask: npt.NDArray[np.bool_] | None = None
    depth_mean: float | None = None
    lead_depth_mean: float | None = None
    tension_mean: float | None = None
    from_rate: bool = False


@dataclass(frozen=True)
class Band:
    """The excited band and the Welch window used for every PSD of a segment.

    Attributes
    ----------
    fmin, fmax
        The band's edges [Hz].
    window_s
        The Welch window [s] (``None``: the spectral module's default).
    fs
        The rate [Hz] the records are compared at.
    band_db
        The band spans where the input's PSD is within this many dB of its peak.
    """

    fmin: float
    fmax: float
    window_s: float | None
    fs: float
    band_db: float = DEFAULT_BAND_DB

    def to_dict(self) -> dict[str, float | None]:
        """The band as JSON-ready numbers (``fmin_hz``, ``fmax_hz``, ``psd_window_s``, ``fs_hz``)."""
        return {"fmin_hz": self.fmin, "fmax_hz": self.fmax, "psd_window_s": self.window_s,
                "fs_hz": self.fs}


def excited_band(
    a_in: FloatArray, fs: float, window_s: float | None, *, band_db: float = DEFAULT_BAND_DB,
    f_highpass: float = DEFAULT_HIGHPASS_HZ, label: str | None = None,
) -> Band:
    """The band where the input's PSD is within ``band_db`` of its peak; at least three bins wide.

    Parameters
    ----------
    a_in
        The input, the glider's vertical acceleration [m/s²], evenly sampled.
    fs
        Its rate [Hz].
    window_s
        Welch window [s] (``None``: the spectral module's default).
    band_db
        Span of the band below the PSD's peak [dB].
    f_highpass
        Only frequencies at or above this [Hz] count.
    label
        The segment (``"T0:T1"``), named in the error.

    Raises
    ------
    CalibrationError
        No excitation: no power above ``f_highpass``, or a peak less than :data:`SNR_MIN_DB`
        above the acceleration's own noise floor (the median level from max(2·f_peak, 1 Hz) to
        1.5 Hz above it).
    """
    where = f"`segment` {label}: " if label else ""
    p = spectral.welch_psd(a_in, fs, segment_s=window_s)
    m = p.f >= f_highpass
    if not np.any(p.pxx[m] > 0):
        raise CalibrationError(f"{where}the glider's vertical acceleration has no power above "
                               f"{f_highpass:g} Hz: nothing excites the tow; choose a segment with "
                               "waves")
    peak = float(p.pxx[m].max())
    f_peak = float(p.f[m][int(np.argmax(p.pxx[m]))])
    fa = max(2.0 * f_peak, 1.0)
    sel = spectral.band_mask(p.f, fa, min(fa + 1.5, 0.8 * fs / 2))
    floor = float(np.median(p.pxx[sel])) if np.count_nonzero(sel) >= 3 else 0.0
    if floor > 0 and peak < 10 ** (SNR_MIN_DB / 10) * floor:
        raise CalibrationError(
            f"{where}no excitation: the glider's vertical-acceleration PSD peaks "
            f"{10 * math.log10(peak / floor):.1f} dB above its noise floor (need ≥ {SNR_MIN_DB:g} "
            "dB); choose a segment with waves")
    on = m & (p.pxx >= peak * 10 ** (-band_db / 10))
    idx = np.flatnonzero(on)
    lo, hi = int(idx[0]), int(idx[-1])
    while hi - lo < 2:
        lo, hi = max(1, lo - 1), min(len(p.f) - 1, hi + 1)
    return Band(float(p.f[lo]), float(p.f[hi]), window_s, fs, band_db)


def _noise_floor(p: spectral.PSD, band: Band) -> float:
    fa = max(2.0 * band.fmax, 1.0)
    sel = spectral.band_mask(p.f, fa, min(fa + 1.5, 0.8 * band.fs / 2))
    return float(np.median(p.pxx[sel])) if np.count_nonzero(sel) >= 3 else 0.0


def _mean(x: FloatArray | None) -> float | None:
    return None if x is None else float(np.mean(x))


def features(series: Series, band: Band, measured: Features | None = None) -> Features:
    """PSDs over the band, mean and variance of pitch, dominant pitch frequency, slow means.

    Without ``measured`` this is a measured record: its noise floors and SNR masks are estimated.
    With it, a simulated record: the measured floors are added to its PSDs.

    Parameters
    ----------
    series
        Towed-body pitch [rad], vertical acceleration [m/s²] and (where there are) depths [m,
        down] and tension [N] on the segment's grid.
    band
        The segment's excited band and Welch window.
    measured
        The measured features, when these are a simulation's.
    """
    pitch, accel = series.pitch, series.accel
    use_rate = series.rate is not None and (measured is None or measured.from_rate)
    pang = spectral.welch_psd(pitch, band.fs, segment_s=band.window_s)
    pp = (spectral.welch_psd(series.rate, band.fs, segment_s=band.window_s)
          if use_rate and series.rate is not None else pang)
    pa = spectral.welch_psd(accel, band.fs, segment_s=band.window_s)
    m = spectral.band_mask(pp.f, band.fmin - 1e-9, band.fmax + 1e-9)
    fd, _ = spectral.dominant_frequency(pang.f, pang.pxx, fmin=band.fmin, fmax=band.fmax)
    dm, lm, tm = _mean(series.depth), _mean(series.lead_depth), _mean(series.tension)
    if measured is None:
        fp, fa = _noise_floor(pp, band), _noise_floor(pa, band)
        snr = 10 ** (SNR_MIN_DB / 10)
        span = 10 ** (-band.band_db / 10)

        def keep(p: FloatArray, floor: float) -> npt.NDArray[np.bool_]:
            return (p > 0) & (p >= snr * floor) & (p >= span * float(p.max(initial=0.0)))

        return Features(pp.f[m], pp.pxx[m], pa.pxx[m], float(np.mean(pitch)),
                        pang.variance(fmin=0.5 * pang.df), fd, pp.df, fp, fa, keep(pp.pxx[m], fp),
                        keep(pa.pxx[m], fa), depth_mean=dm, lead_depth_mean=lm, tension_mean=tm,
                        from_rate=use_rate)
    return Features(pp.f[m], pp.pxx[m] + measured.pitch_floor, pa.pxx[m] + measured.accel_floor,
                    float(np.mean(pitch)), pang.variance(fmin=0.5 * pang.df), fd, pp.df,
                    depth_mean=dm, lead_depth_mean=lm, tension_mean=tm, from_rate=use_rate)


def _db(x: FloatArray | float) -> float:
    return float(10.0 * np.log10(max(float(x), 1e-300)))


# -------------------------------------------------------------------------------------------------
# The segment
# -------------------------------------------------------------------------------------------------
@dataclass
class SegmentData:
    """One segment as calibration sees it.

    Attributes
    ----------
    label
        ``"T0:T1"``, seconds from the trial's start.
    t0, t1
        The segment [s] on the glider's clock.
    drive
        The tow-point motion that drives its simulations.
    grid
        The comparison grid [s], glider clock.
    pitch, accel, tow_accel
        Measured towed-body pitch [rad] and vertical acceleration [m/s²], and the glider's
        vertical acceleration [m/s²], on ``grid``.
    band
        The excited band.
    measured
        The measured features.
    series
        The measured records on ``grid`` (pitch, acceleration, depths [m, down], tension [N]).
    groups
        ``"pitch_psd"`` / ``"accel_psd"`` → the bands of compared bins each PSD row averages
        (indices into the excited band's bins).
    options
        The stated parts of the noise model.
    """

    label: str
    t0: float
    t1: float
    drive: Drive
    grid: FloatArray
    pitch: FloatArray
    accel: FloatArray
    tow_accel: FloatArray
    band: Band
    measured: Features
    series: Series | None = None
    groups: dict[str, tuple[IntArray, ...]] = field(default_factory=dict)
    options: NoiseOptions = field(default_factory=NoiseOptions)

    @property
    def meas_series(self) -> Series:
        """The measured records (pitch and acceleration only when ``series`` was not set)."""
        return self.series if self.series is not None else Series(self.pitch, self.accel)


def psd_window(duration_s: float) -> float | None:
    """The Welch window [s] used for a record (``None``: the spectral module's default).

    Parameters
    ----------
    duration_s
        The record's length [s].
    """
    return duration_s / 3.0 if duration_s <= SHORT_RECORD_S else None


def _slow(ch: ChannelRecord | None, offset_s: float, grid: FloatArray, label: str,
          opts: NoiseOptions) -> tuple[FloatArray | None, FloatArray | None]:
    """A slow channel on the grid: (depth [m, down] or tension [N], pressure [Pa] or None)."""
    if ch is None:
        return None, None
    t = ch.t + offset_s
    if t[0] > grid[0] + 1.0 or t[-1] < grid[-1] - 1.0:
        o = float(grid[0])
        raise InputError(None, f"segment {label}",
                         f"the channel {ch.address} covers {t[0] - o:+.1f}..{t[-1] - o:+.1f} s "
                         "around the segment, not all of it; choose a segment it covers or leave "
                         "the channel out ('none')")
    v = resample(t, ch.values, grid)
    if ch.kind == "pressure":
        return hydrostatic_depth(v, rho=opts.water_density, g=opts.gravity, p_atm=opts.p_atm), v
    return v, None


def drive_sigmas(glider: GliderRecord, drive: Drive, opts: NoiseOptions) -> dict[str, float]:
    """The 1σ of a drive's mean speed [m/s] and of its tow point's mean depth [m].

    A RUN's tow point logs its own velocity and depth: both known (0). A sea trial's mean speed is
    the GPS's, whose antenna (the float) and the tow point (the submerged glider) wander apart by
    ``opts.sigma_gps_offset`` along the track: over a segment of T seconds the means differ by
    √2·σ/T. Its tow point's depth is the logged one (``opts.sigma_depth_sensor``) or, when no
    channel logs it, the configured ``tow.depth`` (``opts.sigma_tow_depth``).

    Parameters
    ----------
    glider
        The glider's record.
    drive
        The segment's drive.
    opts
        The stated noise-model parts.

    Returns
    -------
    dict
        ``speed_sigma`` [m/s] and ``tow_depth_sigma`` [m], as :class:`Drive` fields.
    """
    if glider.velocity is not None:  # a RUN's own tow point
        return {"speed_sigma": 0.0, "tow_depth_sigma": 0.0}
    speed = math.sqrt(2.0) * opts.sigma_gps_offset / max(drive.duration_s, 1e-9)
    depth = opts.sigma_depth_sensor if drive.tow_depth is not None else opts.sigma_tow_depth
    return {"speed_sigma": speed, "tow_depth_sigma": depth}


def segment_data(
    label: str,
    glider: GliderRecord,
    body: BodyRecord,
    t0: float,
    t1: float,
    offset_s: float,
    *,
    spinup_s: float = DEFAULT_SPINUP_S,
    fs: float = DEFAULT_FS_HZ,
    f_highpass: float | None = None,
    band_db: float = DEFAULT_BAND_DB,
    options: NoiseOptions | None = None,
) -> SegmentData:
    """Cut one segment out of the records and prepare it for fitting.

    Parameters
    ----------
    label
        The segment's name in messages and results.
    glider, body
        The records.
    t0, t1
        The segment [s] on the glider's clock.
    offset_s
        Clock offset [s], t_glider = t_body + offset_s.
    spinup_s
        Simulated time [s] before the segment.
    fs
        Comparison rate [Hz].
    f_highpass
        High-pass corner [Hz] of the heave integration (default: the band's lower edge, at least
        :data:`~trialkit.simulator.calibrate.signals.DEFAULT_HIGHPASS_HZ`).
    band_db
        Span of the excited band [dB].
    options
        The stated noise-model parts (density and atmospheric reference turn a pressure into
        depth); default :class:`~trialkit.simulator.calibrate.residuals.NoiseOptions`.

    Raises
    ------
    InputError
        The segment lies outside a record, or is shorter than 20 s.
    CalibrationError
        Nothing excites the tow over the segment.
    """
    opts = options or NoiseOptions()
    spans = {"glider acceleration": (glider.t_acc[0], glider.t_acc[-1]),
             "towed-body pitch": (body.t_pitch[0] + offset_s, body.t_pitch[-1] + offset_s),
             "towed-body IMU": (body.t_acc[0] + offset_s, body.t_acc[-1] + offset_s)}
    for what, (a, b) in spans.items():
        if t0 < a - 1e-6 or t1 > b + 1e-6:
            o = float(glider.t_acc[0])
            raise InputError(None, f"segment {label}",
                             f"{t0 - o:.3f}..{t1 - o:.3f} s lies outside the {what} record "
                             f"({a - o:.3f}..{b - o:.3f} s from the trial's start); choose a "
                             "segment inside it")
    if t1 - t0 < 20.0:
        raise InputError(None, f"segment {label}", f"{t1 - t0:.1f} s is too short (need ≥ 20 s)")
    grid = uniform_grid(t0, t1, fs)
    pitch = resample(body.t_pitch + offset_s, body.pitch, grid)
    accel = resample(body.t_acc + offset_s, body.a_up, grid)
    rate = None if body.rate is None else resample(body.t_acc + offset_s, body.rate, grid)
    tow = resample(glider.t_acc, glider.a_up, grid)
    band = excited_band(tow, fs, psd_window(t1 - t0), band_db=band_db,
                        f_highpass=DEFAULT_HIGHPASS_HZ if f_highpass is None else f_highpass,
                        label=label)
    f_hp = max(DEFAULT_HIGHPASS_HZ, band.fmin) if f_highpass is None else f_highpass
    drive = make_drive(glider, t0, t1, spinup_s=spinup_s, fs=fs, f_highpass=f_hp)
    sig = drive_sigmas(glider, drive, opts)
    drive = replace(drive, speed_sigma=sig["speed_sigma"], tow_depth_sigma=sig["tow_depth_sigma"])
    depth, pres = _slow(body.depth, offset_s, grid, label, opts)
    lead, lpres = _slow(body.lead_depth, offset_s, grid, label, opts)
    tension, _ = _slow(body.tension, offset_s, grid, label, opts)
    series = Series(pitch, accel, depth, lead, tension, pres, lpres, rate)
    meas = features(series, band)
    groups = {"pitch_psd": psd_groups(meas.pitch_mask if meas.pitch_mask is not None
                                      else np.ones(len(meas.f), dtype=bool), opts.band_bins),
              "accel_psd": psd_groups(meas.accel_mask if meas.accel_mask is not None
                                      else np.ones(len(meas.f), dtype=bool), opts.band_bins)}
    return SegmentData(label, t0, t1, drive, grid, pitch, accel, tow, band, meas, series, groups,
                       opts)


def simulated_on_grid(resp: Response, seg: SegmentData) -> Series:
    """A response's records on the segment's grid (the tow point's acceleration left out).

    Parameters
    ----------
    resp
        A simulated response (simulation time).
    seg
        The segment (its grid on the glider's clock, its drive's start).
    """
    ts = seg.grid - seg.drive.t_start

    def on(x: FloatArray | None) -> FloatArray | None:
        return None if x is None else resample(resp.t_pitch, x, ts)

    p = resample(resp.t_pitch, resp.pitch, ts)
    a = resample(resp.t_accel, resp.accel, ts)
    if resp.pitch_rate is not None:
        w = resample(resp.t_accel, resp.pitch_rate, ts)
    else:  # differentiated at the model's own rate, before the grid's averaging
        w = resample(resp.t_pitch, np.gradient(resp.pitch, resp.t_pitch), ts)
    return Series(p, a, on(resp.depth), on(resp.lead_depth), on(resp.tension), rate=w)


def simulated_features(resp: Response | Series, seg: SegmentData) -> Features:
    """Features of a simulated response over the segment, computed exactly as the measured ones.

    Parameters
    ----------
    resp
        A simulated response, or its records on the segment's grid (:func:`simulated_on_grid`).
    seg
        The segment (band, measured noise floors).

    Raises
    ------
    CalibrationError
        The simulation returned non-finite values over the segment.
    """
    s = resp if isinstance(resp, Series) else simulated_on_grid(resp, seg)
    arrays = [s.pitch, s.accel] + [x for x in (s.depth, s.lead_depth, s.tension) if x is not None]
    if not all(np.all(np.isfinite(x)) for x in arrays):
        raise CalibrationError("the simulation returned non-finite values over the segment")
    return features(s, seg.band, seg.measured)


def segment_noise(seg: SegmentData, sim: Series) -> SegmentNoise:
    """The standard error of every row of the segment, from its records and one simulation.

    Parameters
    ----------
    seg
        The segment.
    sim
        A simulation driven by the segment's tow-point motion, on its grid
        (:func:`simulated_on_grid`): the reference for the coherence and the simulated − measured
        series of the means.
    """
    band = seg.band
    meas = seg.meas_series
    if not seg.measured.from_rate:
        meas = replace(meas, rate=None)
    pang = spectral.welch_psd(meas.pitch, band.fs, segment_s=band.window_s)
    pp = spectral.welch_psd(meas.spectrum, band.fs, segment_s=band.window_s)
    pa = spectral.welch_psd(meas.accel, band.fs, segment_s=band.window_s)
    mask = spectral.band_mask(pp.f, band.fmin - 1e-9, band.fmax + 1e-9)
    return _segment_noise(meas, sim, pp, pa, pang, mask, seg.groups, band.fs, band.window_s,
                          (band.fmin, band.fmax), seg.options)


def drive_variations(seg: SegmentData) -> list[tuple[str, Drive]]:
    """The segment's drive with each stated uncertainty moved by its 1σ, and that source's name.

    The mean speed (:attr:`Drive.speed_sigma`; one error per segment) and the tow point's mean
    depth (:attr:`Drive.tow_depth_sigma`; one error shared by every segment: one umbilical).

    Parameters
    ----------
    seg
        The segment.
    """
    d = seg.drive
    out = []
    if d.speed_sigma > 0:
        out.append((f"tow speed ±{d.speed_sigma:.2g} m/s ({seg.label})",
                    replace(d, speed=d.speed + d.speed_sigma)))
    if d.tow_depth_sigma > 0:
        out.append((f"tow-point depth ±{d.tow_depth_sigma:.2g} m",
                    replace(d, depth_offset=d.tow_depth_sigma)))
    return out


def with_drive_systematics(seg: SegmentData, noise: SegmentNoise, base: Features,
                           moved: Sequence[tuple[str, Response | str]]
                           ) -> tuple[SegmentNoise, list[str]]:
    """The segment's noise with each drive uncertainty's effect on its rows as a systematic part.

    Each row's change when the source moves by its 1σ is that source's SE for the row, signed,
    so the rows it moves together stay correlated (:func:`~.residuals.whiten`): an error in the
    variables of the drive, carried into the χ² and through it into every interval.

    Parameters
    ----------
    seg
        The segment.
    noise
        Its noise without them.
    base
        The simulation's features at the reference point.
    moved
        Per source (:func:`drive_variations`): its name and the simulation with it moved (or the
        reason it failed).

    Returns
    -------
    tuple
        The noise with the new systematic parts, and the sources that could not be simulated.
    """
    here = segment_rows(base, seg, noise)
    sysd = {t: dict(v) for t, v in noise.systematic.items()}
    bad = []
    for source, r in moved:
        if not isinstance(r, Response):
            bad.append(f"{source}: {r}")
            continue
        try:
            rows = segment_rows(simulated_features(simulated_on_grid(r, seg), seg), seg, noise)
        except CalibrationError as e:
            bad.append(f"{source}: {e}")
            continue
        for target, tr in rows.items():
            if target in here and len(tr.values) == len(here[target].values):
                sysd.setdefault(target, {})[source] = tr.values - here[target].values
    detail = {t: dict(v) for t, v in noise.detail.items()}
    for target, parts in sysd.items():
        det = detail.setdefault(target, {})
        det["systematic"] = {src: np.asarray(a).tolist() for src, a in parts.items()}
    return replace(noise, systematic=sysd, detail=detail), bad


def segment_rows(sim: Features, seg: SegmentData, noise: SegmentNoise) -> dict[str, TargetRows]:
    """Every target's rows on one segment: simulated − measured with their SEs (target units).

    Parameters
    ----------
    sim
        The simulation's features (:func:`simulated_features`).
    seg
        The segment (measured features, PSD bands).
    noise
        The rows' SEs (:func:`segment_noise`).

    Returns
    -------
    dict
        Target → :class:`~trialkit.simulator.calibrate.residuals.TargetRows`, for the targets the
        segment and the model both have.
    """
    meas = seg.measured
    out: dict[str, TargetRows] = {}

    def put(name: str, values: FloatArray) -> None:
        if name in noise.random and len(values):
            out[name] = TargetRows(name, values, noise.random[name],
                                   noise.systematic.get(name, {}), noise.corr.get(name))

    put("pitch_psd", psd_rows(sim.pitch_psd, meas.pitch_psd, seg.groups.get("pitch_psd", ())))
    put("accel_psd", psd_rows(sim.accel_psd, meas.accel_psd, seg.groups.get("accel_psd", ())))
    put("pitch_mean", np.array([math.degrees(sim.pitch_mean - meas.pitch_mean)]))
    for name in ("depth_mean", "lead_depth_mean", "tension_mean"):
        a, b = getattr(sim, name), getattr(meas, name)
        if a is not None and b is not None:
            put(name, np.array([a - b]))
    put("pitch_variance", np.array([_db(sim.pitch_variance) - _db(meas.pitch_variance)]))
    dfreq = (sim.dominant_frequency - meas.dominant_frequency) / meas.df
    put("dominant_frequency", np.array([dfreq if math.isfinite(dfreq) else 0.0]))
    return out


__all__ = [
    "DEFAULT_BAND_DB",
    "DEFAULT_FS_HZ",
    "DEFAULT_SPINUP_S",
    "DEFAULT_WEIGHTS",
    "TARGETS",
    "Band",
    "Features",
    "SegmentData",
    "excited_band",
    "features",
    "make_drive",
    "psd_window",
    "segment_data",
    "segment_noise",
    "segment_rows",
    "simulated_features",
    "simulated_on_grid",
]
