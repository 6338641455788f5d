"""The residuals of calibration: each target's rows, each row divided by its own standard error.

A residual row is simulated − measured, divided by its standard error (SE) from the data
(:mod:`.noise`), so the misfit χ² = ‖r‖² is a chi-square with as many degrees of freedom as rows
(less the fitted parameters) and the covariance means something. The targets (:data:`TARGETS`):

===================== ================================================================ ========
target                one row per …                                                    unit
===================== ================================================================ ========
``pitch_psd``         compared bin of the excited band (or band of ``band_bins`` bins):  dB
                      10·log10(P_sim + floor) − 10·log10(P_meas) of the pitch *rate*
                      (the gyro) where the IMU has one, else of the pitch channel
``accel_psd``         the same for the towed body's vertical acceleration              dB
``pitch_mean``        segment: mean pitch                                              deg
``depth_mean``        segment: mean towed-body depth (pressure sensor or depth channel) m
``lead_depth_mean``   segment: mean lead-fish depth                                    m
``tension_mean``      segment: mean tow tension                                        N
``pitch_variance``    segment: 10·log10 of the pitch variance                          dB
``dominant_frequency`` segment: dominant pitch frequency                               PSD bins
===================== ================================================================ ========

``pitch_variance`` and ``dominant_frequency`` carry what the pitch PSD carries; they enter only
when ``pitch_psd`` does not (:func:`effective_weights`). The pitch spectrum is compared as the
gyro's pitch rate where the towed body's IMU logged one: its errors are white noise, whereas an
attitude filter's pitch carries the body's linear accelerations into the wave band (coherent with
the motion, so no coherence or noise floor reveals it); in dB the rate's (2πf)² cancels between
simulation and measurement.

**Standard errors** (:func:`segment_noise`, from the measured segment and a simulation driven by
its measured tow-point motion, so both share the sea's realisation):

- a PSD row: :meth:`.noise.PSDNoise.band_sd_db` of the measured Welch estimate (its ν) with the
  row's debiased coherence γ² between the simulated and the measured output (what the two share
  does not scatter: √(2ψ′(ν/2)(1 − γ²))); neighbouring rows are correlated (a Hann window's main
  lobe spans bins: R(1) ≈ 0.46 at 50 % overlap, :func:`.noise.welch_bin_correlation`, which the
  logs follow within a few per cent at ν ≈ 10), and the rows are **whitened** with that exact
  correlation, so no information is lost to averaging and none is counted twice;
- a mean: the random part from the correlation time of the simulated − measured series
  (:func:`.noise.se_mean`), and **systematic** parts that no record reveals: the IMU's mounting
  alignment (pitch), the atmospheric reference, the water density and the sensor's offset (depth
  from pressure), the load cell's calibration (tension), each stated in :class:`NoiseOptions`;
- pitch variance: :func:`.noise.se_log_variance_ratio`; dominant frequency:
  :func:`.noise.dominant_frequency_se`.

**Whitening** (:func:`whiten`, :func:`combine`): a target's rows over all segments have the
covariance C = D·R·D + Σ_sources a·aᵀ, D the random SEs, R their correlation within a segment
(PSD bins; segments are independent), a a systematic source's SE per row: a systematic part is one
error shared by every segment (one IMU, one day's weather, one sea), not one per segment. The rows
are whitened by the Cholesky factor of C (L⁻¹ with C = L·Lᵀ): independent unit-variance rows, so
χ² is a chi-square with as many degrees of freedom as rows. For a mean that is exactly the profile
over one Gaussian nuisance per source, with no row spent on it; for one segment it is division by
√(random² + Σ systematic²).

Everything here is SI inside (radians, metres, newtons); rows are reported in the units above.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.linalg

from ... import spectral
from ...units import G0
from . import noise

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.intp]

TARGETS: dict[str, tuple[str, str]] = {
    "pitch_psd": ("dB", "towed-body pitch log-PSD, band means over the excited band"),
    "accel_psd": ("dB", "towed-body vertical-acceleration log-PSD, band means"),
    "pitch_mean": ("deg", "mean towed-body pitch"),
    "depth_mean": ("m", "mean towed-body depth"),
    "lead_depth_mean": ("m", "mean lead-fish depth"),
    "tension_mean": ("N", "mean tow tension"),
    "pitch_variance": ("dB", "10·log10 of the pitch variance (only without pitch_psd)"),
    "dominant_frequency": ("PSD bins", "dominant pitch frequency (only without pitch_psd)"),
}
"""Each target's unit (of its rows and its misfit) and what it compares."""

PSD_TARGETS = ("pitch_psd", "accel_psd")
MEAN_TARGETS = ("pitch_mean", "depth_mean", "lead_depth_mean", "tension_mean")
REDUNDANT_WITH_PITCH_PSD = ("pitch_variance", "dominant_frequency")

DEFAULT_WEIGHTS: dict[str, float] = {k: 1.0 for k in TARGETS}
"""Weight of each target (multiplies its SE-scaled rows); 0 leaves a target out. A weight other
than 0 or 1 makes the misfit no χ² (the result says so)."""

BAND_BINS = 1
"""Bins per PSD row: 1, every compared bin its own row (whitened with the bins' exact correlation);
k > 1 averages k contiguous bins per row (fewer rows, the same whitening between them)."""


def effective_weights(weights: Mapping[str, float]) -> dict[str, float]:
    """The weights as used: ``pitch_variance`` and ``dominant_frequency`` only without ``pitch_psd``.

    Parameters
    ----------
    weights
        Target → weight [–] (:data:`TARGETS`).
    """
    w = {k: float(weights.get(k, 0.0)) for k in TARGETS}
    if w["pitch_psd"] > 0:
        for k in REDUNDANT_WITH_PITCH_PSD:
            w[k] = 0.0
    return w


@dataclass(frozen=True)
class NoiseOptions:
    """The stated parts of the noise model: what the records themselves cannot reveal.

    Attributes
    ----------
    sigma_alignment
        1σ [rad] of the IMU's mounting alignment on the towed body (and the attitude filter's
        bias): every pitch sample shifts alike. Default 0.25° (a jig-mounted IMU).
    water_density, sigma_density
        Sea-water density [kg/m³] turning pressure into depth, and its 1σ (default 1025 ± 2.5:
        temperature and salinity not measured).
    p_atm, sigma_p_atm
        Atmospheric reference [Pa] of an absolute pressure sensor and its 1σ (default the standard
        atmosphere ± 500 Pa: the day's weather, 5 hPa, when no barometer logged it).
    sigma_depth_sensor
        1σ [m] of a depth or pressure sensor's offset (its calibration; default 0.05 m).
    sigma_tension
        1σ of a load cell's calibration, relative to the mean tension [–] (default 0.02).
    sigma_gps_offset
        1σ [m] of the tow point's along-track wander relative to the GPS antenna (a wave glider's
        float; default 0.5 m, the submerged glider on its 6 m umbilical): the mean speed over a
        segment of T seconds is then known to √2·σ/T, carried into every row through its
        sensitivity to the speed (one simulation per segment). 0 for a RUN, whose tow point
        logs its own velocity.
    sigma_tow_depth
        1σ [m] of the tow point's mean depth when no channel logs it (default 0.5 m: a wave
        glider's tow point hangs below its umbilical's length by the float's draft and the
        attachment offsets, 0.45 m for the baseline glider, which a nominal ``tow.depth`` leaves
        out), carried into the rows like the speed; a logged tow-point depth (``depth=``) sets
        the depth and its sensor's ``sigma_depth_sensor`` applies instead.
    gravity
        [m/s²] for pressure → depth.
    psd_floor_db
        The smallest SE of a PSD row [dB] (default 0.05): what the simulator reproduces of a record
        it made itself, re-driven by the record's own tow-point motion (0.01 dB for towsim, here
        with a margin). The coherence of a noise-free record (a RUN's pitch) with a simulation of
        it tends to 1 as the fit nears the truth, and its SE with it; this floor keeps the
        simulator's numerical reproducibility from counting as a misfit.
    band_bins
        Bins per PSD row (:data:`BAND_BINS`; 1: every compared bin).
    """

    sigma_alignment: float = math.radians(0.25)
    water_density: float = noise.SEA_WATER_DENSITY
    sigma_density: float = 2.5
    p_atm: float = noise.STANDARD_ATMOSPHERE_PA
    sigma_p_atm: float = 500.0
    sigma_depth_sensor: float = 0.05
    sigma_tension: float = 0.02
    sigma_gps_offset: float = 0.5
    sigma_tow_depth: float = 0.5
    gravity: float = G0
    psd_floor_db: float = 0.05
    band_bins: int = BAND_BINS

    def to_dict(self) -> dict[str, float]:
        """The options as JSON-ready numbers (SI; the alignment also in degrees)."""
        return {"sigma_alignment_rad": self.sigma_alignment,
                "sigma_alignment_deg": math.degrees(self.sigma_alignment),
                "water_density_kg_m3": self.water_density,
                "sigma_density_kg_m3": self.sigma_density, "p_atm_pa": self.p_atm,
                "sigma_p_atm_pa": self.sigma_p_atm, "sigma_depth_sensor_m": self.sigma_depth_sensor,
                "sigma_tension_relative": self.sigma_tension,
                "sigma_gps_offset_m": self.sigma_gps_offset,
                "sigma_tow_depth_m": self.sigma_tow_depth, "psd_floor_db": self.psd_floor_db,
                "band_bins": float(self.band_bins)}

    def text(self) -> str:
        """One line stating the assumptions."""
        return (f"noise model: IMU alignment ±{math.degrees(self.sigma_alignment):.2g}°, "
                f"sea water {self.water_density:g} ± {self.sigma_density:g} kg/m³, "
                f"atmosphere {self.p_atm:g} ± {self.sigma_p_atm:g} Pa, depth sensor "
                f"±{self.sigma_depth_sensor:g} m, tension ±{100 * self.sigma_tension:g} %, "
                f"tow point ±{self.sigma_gps_offset:g} m along track from the GPS and "
                f"±{self.sigma_tow_depth:g} m in depth when not logged, PSD "
                f"rows ≥ {self.psd_floor_db:g} dB; "
                + ("every compared PSD bin a row" if self.band_bins == 1 else
                   f"PSD rows are means of {self.band_bins} bins")
                + ", whitened by the Welch bin correlation")


# =================================================================================================
# Rows of one segment
# =================================================================================================
@dataclass(frozen=True)
class TargetRows:
    """One target's rows on one segment: simulated − measured, with their standard errors.

    Attributes
    ----------
    target
        The target (:data:`TARGETS`).
    values
        Simulated − measured per row, in the target's unit.
    random
        The random SE per row (target unit): for a PSD band its whole SE.
    systematic
        Source → SE per row (target unit) of errors every segment shares (means only).
    corr
        Correlation of the random parts between the rows (PSD rows; ``None``: independent).
    """

    target: str
    values: FloatArray
    random: FloatArray
    systematic: dict[str, FloatArray] = field(default_factory=dict)
    corr: FloatArray | None = None

    @property
    def se(self) -> FloatArray:
        """Total SE per row: random and systematic in quadrature (target unit)."""
        v = self.random**2 + sum((a**2 for a in self.systematic.values()), np.zeros_like(self.random))
        return np.asarray(np.sqrt(v), dtype=np.float64)


@dataclass(frozen=True)
class SegmentNoise:
    """The SEs of one segment's rows (target units), and how they came about.

    Attributes
    ----------
    random
        Target → random SE per row.
    systematic
        Target → source → systematic SE per row.
    detail
        Per target, JSON-ready numbers: ν, mean coherence, correlation times, the parts.
    corr
        Target → correlation between its rows (the PSD targets).
    """

    random: dict[str, FloatArray]
    systematic: dict[str, dict[str, FloatArray]]
    detail: dict[str, dict[str, Any]]
    corr: dict[str, FloatArray] = field(default_factory=dict)


def psd_groups(mask: npt.NDArray[np.bool_], k: int = BAND_BINS) -> tuple[IntArray, ...]:
    """Bands of about ``k`` contiguous compared bins (indices into the band's bins).

    Each run of consecutive ``True`` bins is split evenly into ``max(1, round(len/k))`` bands.

    Parameters
    ----------
    mask
        The compared bins of the excited band.
    k
        Bins per band.
    """
    idx = np.flatnonzero(mask)
    if len(idx) == 0:
        return ()
    runs = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    out: list[IntArray] = []
    for run in runs:
        out += [np.asarray(g, dtype=np.intp) for g in
                np.array_split(run, max(1, round(len(run) / k))) if len(g)]
    return tuple(out)


def _db(x: FloatArray | float) -> FloatArray:
    return np.asarray(10.0 * np.log10(np.maximum(x, 1e-300)), dtype=np.float64)


def psd_rows(sim_psd: FloatArray, meas_psd: FloatArray, groups: Sequence[IntArray]) -> FloatArray:
    """Band means of 10·log10(P_sim) − 10·log10(P_meas) [dB], one per group.

    Parameters
    ----------
    sim_psd, meas_psd
        The simulated (with the measured noise floor added) and measured PSDs over the excited
        band [unit²/Hz].
    groups
        :func:`psd_groups`.
    """
    floor = 1e-12 * max(float(meas_psd.max(initial=0.0)), 1e-300)
    d = _db(sim_psd + floor) - _db(meas_psd + floor)
    return np.array([float(d[g].mean()) for g in groups])


def group_correlation(groups: Sequence[IntArray], corr: npt.ArrayLike) -> FloatArray:
    """Correlation between the means of bin groups, from the bins' correlation R(d).

    Parameters
    ----------
    groups
        Bin indices of each group (:func:`psd_groups`).
    corr
        R(d), d = 0 … (:func:`.noise.welch_bin_correlation`); 0 beyond its last lag.

    Returns
    -------
    numpy.ndarray
        G × G: ∑_{i∈a, j∈b} R(|i − j|) / √(S_aa·S_bb).
    """
    r = np.asarray(corr, dtype=np.float64)
    n = len(groups)
    s = np.zeros((n, n))
    for a in range(n):
        for b in range(a, n):
            lag = np.abs(groups[a][:, None] - groups[b][None, :])
            v = float(np.where(lag < len(r), r[np.minimum(lag, len(r) - 1)], 0.0).sum())
            s[a, b] = s[b, a] = v
    d = np.sqrt(np.diag(s))
    return np.asarray(s / np.outer(d, d), dtype=np.float64) if n else np.zeros((0, 0))


@dataclass(frozen=True)
class Series:
    """One record on a segment's comparison grid (measured, or a simulation's).

    Attributes
    ----------
    pitch
        Pitch [rad].
    accel
        Vertical acceleration [m/s², up].
    depth, lead_depth
        Towed-body and lead-fish depth [m, positive down], or ``None``.
    tension
        Tow tension [N], or ``None``.
    pressure
        The towed body's absolute pressure [Pa] when its depth came from one (measured only).
    lead_pressure
        The same for the lead fish.
    rate
        Pitch rate [rad/s] (the gyro's, or the simulation's), or ``None``: the pitch spectrum is
        then compared from ``pitch``.
    """

    pitch: FloatArray
    accel: FloatArray
    depth: FloatArray | None = None
    lead_depth: FloatArray | None = None
    tension: FloatArray | None = None
    pressure: FloatArray | None = None
    lead_pressure: FloatArray | None = None
    rate: FloatArray | None = None

    @property
    def spectrum(self) -> FloatArray:
        """What the pitch spectrum is computed from: the pitch rate if there is one, else pitch."""
        return self.rate if self.rate is not None else self.pitch


def _mean_noise(name: str, meas: FloatArray, sim: FloatArray, fs: float,
                pressure: FloatArray | None, opts: NoiseOptions
                ) -> tuple[float, dict[str, float], dict[str, Any]]:
    if pressure is not None:
        ms = noise.se_mean_depth(pressure, fs, rho=opts.water_density, g=opts.gravity,
                                 p_atm=opts.p_atm, sigma_p_atm=opts.sigma_p_atm,
                                 sigma_rho=opts.sigma_density,
                                 sigma_sensor=opts.sigma_depth_sensor * opts.water_density
                                 * opts.gravity, simulated_depth=sim)
        return ms.random, dict(ms.systematic), {"tau_s": ms.tau_s, "reliable": ms.reliable,
                                                "from": "pressure"}
    it = noise.integrated_time(sim - meas)
    rnd = float(noise.se_mean(sim - meas))
    if name == "tension_mean":
        sys = {"calibration": opts.sigma_tension * abs(float(meas.mean()))}
    else:
        sys = {"sensor": opts.sigma_depth_sensor}
    return rnd, sys, {"tau_s": float(it.tau) / fs, "reliable": bool(it.reliable),
                      "from": "depth channel" if name != "tension_mean" else "load cell"}


def _slow_noise(meas: Series, sim: Series, fs: float, opts: NoiseOptions,
                rnd: dict[str, FloatArray], sysd: dict[str, dict[str, FloatArray]],
                det: dict[str, dict[str, Any]], corr: dict[str, FloatArray]) -> SegmentNoise:
    """The depths' and the tension's SEs, added to those given; the segment's noise."""
    for name, attr, pres in (("depth_mean", "depth", meas.pressure),
                             ("lead_depth_mean", "lead_depth", meas.lead_pressure),
                             ("tension_mean", "tension", None)):
        mv, sv = getattr(meas, attr), getattr(sim, attr)
        if mv is None or sv is None:
            continue
        r, sy, d = _mean_noise(name, mv, sv, fs, pres, opts)
        rnd[name] = np.array([r])
        sysd[name] = {k: np.array([v]) for k, v in sy.items()}
        det[name] = d
    for k in rnd:
        det.setdefault(k, {})
        det[k]["random"] = rnd[k].tolist()
        if k in sysd:
            det[k]["systematic"] = {s: v.tolist() for s, v in sysd[k].items()}
    return SegmentNoise(rnd, sysd, det, corr)


def segment_noise(
    meas: Series,
    sim: Series,
    meas_pitch_psd: spectral.PSD,
    meas_accel_psd: spectral.PSD,
    meas_angle_psd: spectral.PSD,
    band_mask: npt.NDArray[np.bool_],
    groups: Mapping[str, Sequence[IntArray]],
    fs: float,
    window_s: float | None,
    band: tuple[float, float],
    opts: NoiseOptions,
) -> SegmentNoise:
    """The SE of every row of one segment, from its measured records and one simulation.

    Parameters
    ----------
    meas, sim
        The measured records and a simulation driven by their tow-point motion, on one grid.
    meas_pitch_psd, meas_accel_psd
        The measured Welch PSDs of the pitch spectrum's series (:attr:`Series.spectrum`) and the
        vertical acceleration (their ν and bin correlation).
    meas_angle_psd
        The measured pitch angle's PSD (the dominant frequency's SE).
    band_mask
        The excited band's bins in those PSDs.
    groups
        ``"pitch_psd"`` / ``"accel_psd"`` → :func:`psd_groups` of the compared bins.
    fs
        Grid rate [Hz].
    window_s
        Welch window [s] (``None``: the spectral module's default), as the PSDs.
    band
        The excited band (fmin, fmax) [Hz].
    opts
        The stated systematic parts.
    """
    rnd: dict[str, FloatArray] = {}
    sysd: dict[str, dict[str, FloatArray]] = {}
    det: dict[str, dict[str, Any]] = {}
    corr: dict[str, FloatArray] = {}
    sim_spec = sim.rate if meas.rate is not None and sim.rate is not None else sim.pitch
    meas_spec = meas.rate if meas.rate is not None and sim.rate is not None else meas.pitch
    for name, s, m, psd in (("pitch_psd", sim_spec, meas_spec, meas_pitch_psd),
                            ("accel_psd", sim.accel, meas.accel, meas_accel_psd)):
        gr = list(groups.get(name, ()))
        pn = noise.psd_noise(psd)
        coh = spectral.transfer(s, m, fs, segment_s=window_s).coherence[band_mask]
        gam = noise.debiased_coherence(coh, pn.nu)
        if len(gam) >= 3:  # one bin's coherence scatters: its 3-bin running mean
            gam = np.convolve(np.pad(gam, 1, mode="edge"), np.ones(3) / 3.0, mode="valid")
        g_row = [float(gam[g].mean()) for g in gr]
        rnd[name] = np.array([max(pn.band_sd_db(len(g), coherence=c, between_bands=False),
                                  opts.psd_floor_db) for g, c in zip(gr, g_row, strict=True)])
        corr[name] = group_correlation(gr, pn.corr)
        det[name] = {"nu": pn.nu, "bins": [len(g) for g in gr], "coherence": g_row,
                     "sd_bin_db": pn.sd_db, "bin_correlation": pn.corr.tolist()}
    if not np.std(meas.pitch) > 0:  # no pitch recorded (a constant): no pitch rows
        for k in ("pitch_psd", "pitch_mean", "pitch_variance", "dominant_frequency"):
            rnd.pop(k, None)
            det.pop(k, None)
        return _slow_noise(meas, sim, fs, opts, rnd, sysd, det, corr)
    pm = noise.se_mean_pitch(meas.pitch, fs, sigma_alignment=opts.sigma_alignment,
                             simulated_pitch=sim.pitch)
    rnd["pitch_mean"] = np.array([math.degrees(pm.random)])
    sysd["pitch_mean"] = {k: np.array([math.degrees(v)]) for k, v in pm.systematic.items()}
    det["pitch_mean"] = {"tau_s": pm.tau_s, "reliable": pm.reliable}
    _slow_noise(meas, sim, fs, opts, rnd, sysd, det, corr)
    rnd["pitch_variance"] = np.array([float(noise.se_log_variance_ratio(sim.pitch, meas.pitch))])
    fb = meas_angle_psd.f
    g_all = float(np.mean(noise.debiased_coherence(
        spectral.transfer(sim.pitch, meas.pitch, fs, segment_s=window_s).coherence[band_mask],
        meas_angle_psd.dof))) if np.any(band_mask) else 0.0
    pn = noise.psd_noise(meas_angle_psd)
    fse = noise.dominant_frequency_se(fb, meas_angle_psd.pxx, pn.nu, pn.corr, fmin=band[0],
                                      fmax=band[1], coherence=g_all)
    rnd["dominant_frequency"] = np.array([fse / meas_angle_psd.df if math.isfinite(fse) else 1.0])
    for k in rnd:
        det.setdefault(k, {})
        det[k]["random"] = rnd[k].tolist()
        if k in sysd:
            det[k]["systematic"] = {s: v.tolist() for s, v in sysd[k].items()}
    return SegmentNoise(rnd, sysd, det, corr)


# =================================================================================================
# The residual vector over one or several segments
# =================================================================================================
@dataclass(frozen=True)
class ResidualBlock:
    """One target's rows over every segment, in its unit and scaled by their SEs.

    Attributes
    ----------
    target
        The target's name (:data:`TARGETS`).
    values
        Simulated − measured per row (target unit), segments in order.
    se
        The total SE per row (target unit): random and systematic in quadrature.
    weight
        The target's weight (> 0).
    scaled
        The rows whitened by their covariance (systematic parts shared across segments) and
        multiplied by the weight [–]; for one segment weight·values/se.
    segments
        The segment of each row (index).
    """

    target: str
    values: FloatArray
    se: FloatArray
    weight: float
    scaled: FloatArray
    segments: npt.NDArray[np.intp]

    @property
    def chi2(self) -> float:
        """χ² of the block, ‖scaled/weight‖² [–]."""
        return float(np.sum((self.scaled / self.weight) ** 2)) if self.weight else 0.0

    @property
    def rows(self) -> int:
        """Number of rows."""
        return len(self.values)


@dataclass(frozen=True)
class Residuals:
    """The residual vector of one parameter set against the measured segment(s).

    Attributes
    ----------
    vector
        Every weighted block's :attr:`ResidualBlock.scaled`, in :data:`TARGETS` order [–]; the
        optimiser minimises ½·‖vector‖², and ‖vector‖² is χ² when every weight is 1.
    misfit
        Per target in its unit (:data:`TARGETS`): the RMS of its rows (NaN when it has none), and
        ``cost`` = ½·‖vector‖², ``chi2`` = ‖vector‖².
    blocks
        The weighted targets.
    chi2
        Target → χ² of its rows (unweighted), for every target with rows (weighted or not).
    rows
        Target → number of rows, for every target with rows.
    """

    vector: FloatArray
    misfit: dict[str, float]
    blocks: tuple[ResidualBlock, ...] = ()
    chi2: dict[str, float] = field(default_factory=dict)
    rows: dict[str, int] = field(default_factory=dict)

    @property
    def n_eff(self) -> int:
        """The number of independent unit-variance rows in the vector."""
        return len(self.vector)

    @property
    def labels(self) -> list[str]:
        """The target of each element of :attr:`vector`."""
        return [b.target for b in self.blocks for _ in range(b.rows)]

    @classmethod
    def penalty(cls, m: int, value: float) -> Residuals:
        """A parameter set that could not be simulated: every residual at ``value``, cost inf.

        Parameters
        ----------
        m
            Length of the residual vector.
        value
            The residual given to each element [–].
        """
        return cls(np.full(m, value), {"cost": math.inf, "chi2": math.inf})


def whiten(rows: Sequence[TargetRows]) -> tuple[FloatArray, FloatArray]:
    """One target's rows over several segments, whitened by their covariance.

    Parameters
    ----------
    rows
        The target's rows of each segment (random parts correlated within a segment by ``corr``;
        the same systematic sources are one error each, shared by every segment).

    Returns
    -------
    tuple of numpy.ndarray
        The whitened rows [–] and each row's total SE (target unit).
    """
    v = np.concatenate([r.values for r in rows])
    cov = scipy.linalg.block_diag(*[
        np.outer(r.random, r.random) * (np.eye(len(r.values)) if r.corr is None else r.corr)
        for r in rows])
    sources = sorted({s for r in rows for s in r.systematic})
    for s in sources:
        a = np.concatenate([r.systematic.get(s, np.zeros(len(r.values))) for r in rows])
        cov = cov + np.outer(a, a)
    se = np.sqrt(np.diag(cov))
    if len(v) == 1:
        return np.asarray(v / se if se[0] > 0 else np.zeros(1), dtype=np.float64), se
    # a tiny ridge keeps the factor finite when a random part is exactly 0
    ridge = 1e-12 * max(float(np.max(np.diag(cov))), 1e-300)
    chol = np.linalg.cholesky(cov + ridge * np.eye(len(v)))
    return np.asarray(scipy.linalg.solve_triangular(chol, v, lower=True), dtype=np.float64), se


def combine(per_segment: Sequence[Mapping[str, TargetRows]],
            weights: Mapping[str, float]) -> Residuals:
    """The residual vector over one or several segments.

    Parameters
    ----------
    per_segment
        Per segment, target → its rows (targets a segment lacks are absent).
    weights
        Target → weight [–] (:func:`effective_weights` applies); a target with weight 0 is
        reported (``chi2``, ``rows``, ``misfit``) but not in the vector.

    Returns
    -------
    Residuals
    """
    w = effective_weights(weights)
    blocks: list[ResidualBlock] = []
    mis: dict[str, float] = {}
    chi: dict[str, float] = {}
    rows: dict[str, int] = {}
    for name in TARGETS:
        parts = [(i, seg[name]) for i, seg in enumerate(per_segment)
                 if name in seg and len(seg[name].values)]
        if not parts:
            mis[name] = math.nan
            continue
        white, se = whiten([p for _, p in parts])
        vals = np.concatenate([p.values for _, p in parts])
        segs = np.concatenate([np.full(len(p.values), i, dtype=np.intp) for i, p in parts])
        mis[name] = (float(vals[0]) if len(vals) == 1 and name not in PSD_TARGETS
                     else float(np.sqrt(np.mean(vals**2))))
        chi[name] = float(white @ white)
        rows[name] = len(vals)
        if w[name] > 0:
            blocks.append(ResidualBlock(name, vals, se, w[name], w[name] * white, segs))
    vec = np.concatenate([b.scaled for b in blocks]) if blocks else np.zeros(0)
    mis["cost"] = float(0.5 * vec @ vec)
    mis["chi2"] = float(vec @ vec)
    return Residuals(vec, mis, tuple(blocks), chi, rows)


__all__ = [
    "BAND_BINS",
    "DEFAULT_WEIGHTS",
    "MEAN_TARGETS",
    "PSD_TARGETS",
    "TARGETS",
    "NoiseOptions",
    "ResidualBlock",
    "Residuals",
    "SegmentNoise",
    "Series",
    "TargetRows",
    "combine",
    "effective_weights",
    "group_correlation",
    "psd_groups",
    "psd_rows",
    "segment_noise",
    "whiten",
]
