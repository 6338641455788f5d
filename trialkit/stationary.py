"""Stationary stretches of a record: the automatic segments of ``segments --auto`` (DESIGN.md §4).

A stretch is *stationary* when its mean and its variance do not change, in any of its channels, by
more than the record's own noise allows by chance, nor by more than a stated tolerance. The rule
(:func:`find_common_stationary`; :func:`find_stationary` is its one-channel case):

1. **Gaps.** Non-finite samples are dropped. A step between samples longer than ``max_gap_s``
   (default a quarter block) in any channel ends a stretch ("gap in …"); shorter dropouts are
   bridged (a block keeps at least three quarters of its samples) and counted. Only the time every
   channel covers is searched; an angle channel that wraps (:func:`trialkit.stats.wraps`) is
   unwrapped first.
2. **Blocks and their noise.** Each gap-free run is cut into blocks of ``block_s`` (default 60 s,
   at most half of ``min_duration_s``; the run's remainder joins its last block). For every
   channel and block k: the mean m_k and the variance v_k (÷n), and what they would scatter by in a
   stationary series, from the series' own correlation:

   - v_k is modelled as σ²·χ²_ν/ν (a gamma variable) with ν_k = 2n_k / (κ·τ_y): τ_y the integrated
     correlation time [samples] of the squared deviations y = (x − m_k)² and κ = Var(y)/v² (2 for a
     Gaussian series, where ν = n/Σ_l ρ(l)²; no Gaussian assumption is made);
   - Var(m_k) = s_k² = ṽ_k·τ_x/(n_k − τ_x), τ_x ≥ 1 the series' correlation time and ṽ_k the
     median variance of blocks k−2 … k+2 (so that the weights are not as noisy as one block).

   τ_x, τ_y and κ come from groups of :data:`GROUP` (10) consecutive blocks, not from one block: a
   correlation time can only be measured in a series many times longer (Sokal's window,
   :func:`trialkit.stats.correlation_times`, with its first-order mean-removal bias taken out),
   and a one-minute block of a towed body's pitch holds a few of its slow oscillations. Blocks
   whose variance is beyond 4× their group's median (a transient: a dive, a turn) do not take part
   in their group's estimate, and ν_k is the median of blocks k−2 … k+2.
3. **Over-dispersion.** The record checks that noise model: the consecutive differences
   ln(v_{k+1}/v_k) over their model standard deviation √(ψ′(ν_k/2) + ψ′(ν_{k+1}/2)) (ψ′ the
   trigamma function), and (m_{k+1} − m_k)/√(s_k² + s_{k+1}²), should have unit variance. Where
   they scatter more (the mean of the smallest 90 % of their squares, over its value for a unit
   normal; the few real changes do not count), every ν_k is divided, and every s_k² multiplied, by
   that factor φ ≥ 1 (a quasi-likelihood; φ = 1 when the model holds).
4. **Change points: PELT** (Killick, Fearnhead & Eckley 2012, J. Am. Stat. Assoc. 107:1590) on the
   block statistics of all channels together: the cost of a candidate stretch is its −2
   log-likelihood, Σ_c [N_c ln σ̂²_c + Σ_k w_k (m_k − m̄_c)²] with N_c = Σ_k ν_k, σ̂²_c = Σ ν_k v_k /
   N_c and w_k = 1/s_k² — the exact gamma likelihood of the variances (efficient even at ν ≈ 2,
   where a Gaussian on ln v is not) and a Gaussian one for the means. The penalty per change, β,
   is the (1 − α) quantile (α = ``false_alarm``, default 0.01) of the largest single-change
   likelihood ratio — over positions, channels, mean and variance — in :data:`SIMULATIONS` (999)
   records simulated *without* change from the record's own blocks (their ν_k and s_k², times φ;
   φ estimated again in each, as for the record): a parametric bootstrap of the whole test, so that
   β is right for few blocks, for a noise scale that is itself estimated and for the correlation
   between neighbouring positions (a χ² bound would be too lax, a Bonferroni one too strict).
5. **Materiality.** A change must also matter: a boundary is kept only when, in some channel, the
   two neighbours' variances differ by at least the factor ``var_tol`` (1.5) or their means by at
   least ``mean_tol`` (0.5) standard deviations of the quieter one, *and* that component's own
   likelihood ratio reaches β. Boundaries that fail are removed, the weakest first, and the merged
   neighbours tested again. So a 2× variance step ends a stretch once the record can resolve it,
   and a 1.2× one never does, however long and clean the record (which would resolve any change).
6. **Within a stretch** the block means and log-variances get weighted straight-line fits (same
   noise). The stretch is rejected ("trend") when the fitted mean moves by more than ``trend_tol``
   (1.0) standard deviations over the stretch, or the fitted variance by more than ``var_tol``²
   — the slopes at which its two halves would differ by the step tolerances — and that slope is
   significant (above norm⁻¹(1 − α/(4C)) standard errors, C channels). A stretch shorter than
   ``min_duration_s`` (default min(600 s, a tenth of the record), or 8 PSD windows when
   ``psd_seconds`` is set) is rejected.
7. The ``n`` longest accepted stretches become segments ``A1 … AN`` (in time order). Every
   candidate is kept in ``info["candidates"]`` with what ended it (the change: channel, means or
   variance ratio, its likelihood ratio and β) and why it was accepted or rejected.

**Why block statistics and not samples.** A sea-trial series is strongly correlated (waves, the
towed body's slow modes): a change-point rule on samples taken as independent (PELT on the samples,
a CUSUM with the sample variance) finds changes everywhere. The statistics of one-minute blocks are
nearly independent and their noise is known from the series' correlation time; a likelihood on
those is honest about how much a record can say. **Why PELT.** It finds the partition that is
optimal for that likelihood and penalty, not a greedy growth that can be led across a change, in
close to linear time.

**What a record can resolve.** The evidence for a variance change between two stretches of ν₁ and
ν₂ degrees of freedom is about |ln r| / √(2/ν₁ + 2/ν₂) standard deviations: 600 s of white-ish
noise (ν ≈ 1300) resolves a 2× change at 12σ, 600 s of a narrow-band sea response (ν ≈ 140) at
about 4σ, and 600 s of a towed body's slow pitch (ν ≈ 60) hardly at all. ``info["per_channel"]``
gives each channel's median block ν and its over-dispersion factors.

**Measured** (defaults, records at 20 Hz; ``benchmarks/bench_segments.py --auto-rates``;
tests/test_stationary.py checks smaller samples):

=====================================  ========  =============  ===========================
series (unit variance)                 record    records        result
=====================================  ========  =============  ===========================
AR(1), τ = 0.5 s, stationary           1800 s    400            0 % not one stretch
AR(1), τ = 5 s, stationary             1800 s    400            0.75 %
AR(1), τ = 0.5 s, stationary           3 h       100            0 %
AR(1), τ = 5 s, stationary             3 h       100            3 %
JONSWAP sea, Tp 5 s, stationary        1800 s    200            0 %
the same with a 0.02 Hz slow mode      1800 s    200            1 %
AR(1) 0.5 s, variance ×2 at 600 s      1200 s    200            100 % end (99 % within 60 s)
AR(1) 5 s, variance ×2 at 1800 s       3600 s    100            100 % end (72 % within 60 s)
sea + slow mode, ×2 at 600 s           1200 s    200            76 % end (53 % within 60 s)
AR(1) 0.5 s, variance ×1.2 at 600 s    1200 s    200            0.5 % end
AR(1) 5 s, variance ×1.2 at 1800 s     3600 s    100            11 % end
AR(1) 0.5 s, mean +1 σ at 600 s        1200 s    200            100 % end (100 % within 60 s)
AR(1) 5 s, mean +1 σ at 1800 s         3600 s    100            100 % end (88 % within 60 s)
=====================================  ========  =============  ===========================

So the false-alarm rate stays near the stated α = 1 % for these series (3 % for the most
correlated one over 3 h, where the noise model is most optimistic); a 2× variance step ends a
stretch wherever the record resolves it (a 600 s side of the slow-mode sea gives about 4σ of
evidence, hence 76 %); a 1.2× step ends one only when the noise lets its estimate reach the
1.5× tolerance (11 % with τ = 5 s, where the two halves' variances scatter by ±10 %).

Units: times in seconds from the trial's first sample; every number in ``info`` is in the
channel's SI unit (named beside it); the ``reason`` and ``detail`` texts are for display (degrees
for angles).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
import scipy.signal
import scipy.special
import scipy.stats

from . import stats, units
from .errors import InputError
from .spans import Segment

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

DEFAULTS: dict[str, float | None] = {
    "block_s": None,
    "min_duration_s": None,
    "mean_tol": 0.5,
    "var_tol": 1.5,
    "trend_tol": 1.0,
    "false_alarm": 0.01,
    "max_gap_s": None,
    "highpass_hz": None,
}
"""The rule's settings and their defaults (``None``: derived from the record, see the module notes;
``highpass_hz`` ``None`` or 0 in ``info["rule"]``: the channels as recorded)."""

DEFAULT_BLOCK_S = 60.0
"""Block length [s] unless half of ``min_duration_s`` is shorter."""
_TRIM90 = float(scipy.stats.chi2.cdf(scipy.stats.chi2.ppf(0.9, 1), 3) / 0.9)
"""Mean of the smallest 90 % of z² for a unit normal z (E[z²; z² < q₀.₉]/0.9 = P(χ²₃ < q₀.₉)/0.9)."""
_LOCAL = 2
"""Half-width [blocks] of the running medians of block variances and dof (step 2)."""
GROUP = 10
"""Consecutive blocks whose samples together give the correlation times of each of them (step 2)."""
OUTLIER = 4.0
"""Blocks whose variance is beyond this factor of their group's median do not set its noise."""
SIMULATIONS = 999
"""Records simulated without change that give the threshold of the change statistic (step 4)."""
SEED = 20240501
"""Seed of those simulations: the same record always gives the same threshold."""


# -- the channels
# ------------------------------------------------------------------------------------
@dataclass
class _Channel:
    """One channel's finite samples (times [s], values in SI)."""

    address: str
    unit: str
    t: FloatArray
    x: FloatArray
    dt: float
    unwrapped: bool = False


@dataclass
class _Blocks:
    """One channel's block statistics over one run (arrays of length K)."""

    n: IntArray
    mean: FloatArray
    var: FloatArray
    nu: FloatArray
    """Effective degrees of freedom of ``var`` before the over-dispersion factor."""
    s2: FloatArray
    """Variance of ``mean`` [unit²] before the over-dispersion factor."""


@dataclass
class _Run:
    """A gap-free stretch of the common time and its blocks."""

    t0: float
    t1: float
    ended_by: str
    edges: FloatArray  # K + 1 block edges [s]
    blocks: dict[str, _Blocks] = field(default_factory=dict)
    bridged: int = 0
    longest_bridged_s: float = 0.0


def _channel(address: str, t: npt.ArrayLike, x: npt.ArrayLike, unit: str) -> _Channel:
    tt = np.asarray(t, dtype=np.float64)
    xx = np.asarray(x, dtype=np.float64)
    if tt.shape != xx.shape or tt.ndim != 1:
        raise InputError(None, f"channel {address!r}", f"times and samples differ in shape "
                         f"({tt.shape} and {xx.shape})", parameter="channel")
    ok = np.isfinite(tt) & np.isfinite(xx)
    tt, xx = tt[ok], xx[ok]
    if len(tt) > 1 and np.any(tt[1:] < tt[:-1]):
        order = np.argsort(tt, kind="stable")
        tt, xx = tt[order], xx[order]
    wrapped = stats.wraps(xx, unit)
    if wrapped:
        xx = stats.unwrap(xx)
    steps = np.diff(tt)
    steps = steps[steps > 0]
    dt = float(np.median(steps)) if len(steps) else math.nan
    return _Channel(address, unit, tt, xx, dt, wrapped)


def _highpassed(c: _Channel, f_c: float, max_gap_s: float) -> _Channel:
    """The channel above ``f_c`` [Hz]: a zero-phase 4th-order Butterworth high-pass.

    It runs over each gap-free piece (a step longer than ``max_gap_s``, or 2 samples, ends one); a
    piece too short for the filter's padding is left out (its samples dropped).
    """
    if not math.isfinite(c.dt) or c.dt <= 0 or f_c >= 0.5 / c.dt:
        raise InputError(None, f"highpass_hz {f_c!r}", f"expected a frequency below the Nyquist "
                         f"frequency of {c.address!r} ({0.5 / c.dt:g} Hz)", parameter="highpass_hz")
    sos = scipy.signal.butter(4, f_c, btype="highpass", fs=1.0 / c.dt, output="sos")
    gap = max(2.0 * c.dt, max_gap_s)
    cuts = np.flatnonzero(np.diff(c.t) > gap) + 1
    keep_t, keep_x = [], []
    for a, b in zip(np.r_[0, cuts], np.r_[cuts, len(c.t)], strict=True):
        if b - a <= 3 * (2 * len(sos) + 1):  # sosfiltfilt's default padding
            continue
        keep_t.append(c.t[a:b])
        keep_x.append(scipy.signal.sosfiltfilt(sos, c.x[a:b]))
    t = np.concatenate(keep_t) if keep_t else c.t[:0]
    x = np.concatenate(keep_x) if keep_x else c.x[:0]
    return _Channel(c.address, c.unit, t, x, c.dt, c.unwrapped)


# -- settings
# ----------------------------------------------------------------------------------------
def _settings(opts: Mapping[str, Any], span: float) -> dict[str, float]:
    unknown = sorted(set(opts) - set(DEFAULTS))
    if unknown:
        raise InputError(None, unknown[0], f"not a setting of the stationarity rule (settings: "
                         f"{', '.join(DEFAULTS)})", parameter=unknown[0])
    s: dict[str, Any] = {**DEFAULTS, **{k: v for k, v in opts.items() if v is not None}}
    for k, v in s.items():
        if v is None:
            continue
        ok = isinstance(v, int | float) and math.isfinite(v) and v > 0
        if k == "false_alarm":
            ok = ok and v < 1
        if not ok:
            rng = "a number in (0, 1)" if k == "false_alarm" else "a positive finite number"
            raise InputError(None, f"{k} {v!r}", f"expected {rng}", parameter=k)
    if s["min_duration_s"] is None:
        s["min_duration_s"] = min(600.0, span / 10.0)
    if s["block_s"] is None:
        s["block_s"] = min(DEFAULT_BLOCK_S, s["min_duration_s"] / 2.0) if s["min_duration_s"] > 0 \
            else DEFAULT_BLOCK_S
    if s["max_gap_s"] is None:
        s["max_gap_s"] = s["block_s"] / 4.0
    if s["highpass_hz"] is None:
        s["highpass_hz"] = 0.0  # off: the record as it is
    return {k: float(v) for k, v in s.items()}


# -- runs and blocks
# ---------------------------------------------------------------------------------
def _runs(chans: list[_Channel], block_s: float, max_gap_s: float, single: bool
          ) -> tuple[list[_Run], list[tuple[float, float, str]]]:
    """The common gap-free runs, each cut into blocks; and the too-short runs (t0, t1, ended)."""
    lo = max(float(c.t[0]) for c in chans)
    hi = min(float(c.t[-1]) for c in chans)
    dead: list[tuple[float, float, str]] = []
    bridged: list[tuple[float, float]] = []
    for c in chans:
        steps = np.diff(c.t)
        label = "gap" if single else f"gap in {c.address}"
        for i in np.flatnonzero(steps > max_gap_s):
            dead.append((float(c.t[i]), float(c.t[i + 1]), label))
        small = np.flatnonzero((steps > 3.0 * c.dt) & (steps <= max_gap_s))
        bridged += [(float(c.t[i]), float(steps[i])) for i in small]
    dead.sort()
    runs: list[_Run] = []
    short: list[tuple[float, float, str]] = []
    start = lo
    pieces: list[tuple[float, float, str]] = []
    for a, b, label in dead:
        if b <= start:
            continue
        if a > start:
            pieces.append((start, min(a, hi), label))
        start = max(start, b)
        if start >= hi:
            break
    if start < hi:
        pieces.append((start, hi, "end of record"))
    ref = chans[0].t
    for a, b, label in pieces:
        # the run's own first and last sample of the reference channel
        i0, i1 = np.searchsorted(ref, [a, b], side="left")[0], np.searchsorted(ref, b, "right") - 1
        if i1 < i0:
            continue
        a, b = float(ref[i0]), float(ref[i1])
        k = int((b - a) // block_s)
        if k < 1:
            short.append((a, b, label))
            continue
        edges = a + block_s * np.arange(k + 1, dtype=np.float64)
        edges[-1] = b
        run = _Run(a, b, label, edges)
        inside = [g for g in bridged if a <= g[0] < b]
        run.bridged = len(inside)
        run.longest_bridged_s = max((g[1] for g in inside), default=0.0)
        runs.append(run)
    return runs, short


def _block_stats(c: _Channel, edges: FloatArray) -> _Blocks:
    """Means, variances and their noise for the blocks between ``edges`` (module notes, step 2)."""
    idx = np.searchsorted(c.t, edges, side="left")
    idx[-1] = np.searchsorted(c.t, edges[-1], side="right")
    n = np.diff(idx).astype(np.int64)
    k = len(n)
    nn = np.maximum(n, 1).astype(np.float64)
    xs = c.x[idx[0]: idx[-1]]
    starts = idx[:-1] - idx[0]
    has = n > 0
    mean = np.full(k, np.nan)
    var = np.zeros(k)
    if len(xs):
        mean[has] = np.add.reduceat(xs, starts[has]) / nn[has]
        dev = xs - np.repeat(np.nan_to_num(mean), n)
        var[has] = np.add.reduceat(dev * dev, starts[has]) / nn[has]
    else:
        dev = xs
    tau_x = np.ones(k)
    tau_y = np.ones(k)
    kurt = np.full(k, 2.0)  # Var(y)/v², 2 for a Gaussian
    for g0, g1 in _groups(k):
        # the group's blocks within a factor OUTLIER of its median block variance: one transient
        # block (a dive, a turn) does not set the noise of its neighbours
        gv = var[g0:g1]
        med = float(np.median(gv))
        if med <= 0:
            continue
        keep = np.flatnonzero((gv >= med / OUTLIER) & (gv <= med * OUTLIER)) + g0
        if len(keep) < 2:
            keep = np.arange(g0, g1)
        sel = np.concatenate([np.arange(starts[j], starts[j] + n[j]) for j in keep])
        if len(sel) < 8:
            continue
        y = dev[sel] ** 2 / med
        kurt[g0:g1] = float(y.var()) / float(y.mean()) ** 2
        tau_x[g0:g1] = _tau(xs[sel])
        tau_y[g0:g1] = _tau(y)
    with np.errstate(divide="ignore", invalid="ignore"):
        nu = 2.0 * nn / (np.maximum(kurt, 1e-12) * np.maximum(tau_y, 1.0))
    nu = np.clip(np.nan_to_num(nu, nan=1.0), 1.0, nn)
    nu = np.where(var > 0, nu, nn)
    tx = np.maximum(tau_x, 1.0)
    local = _running_median(var, _LOCAL)
    s2 = local * tx / np.maximum(nn - tx, 1.0)
    return _Blocks(n, mean, var, nu, s2)


def _groups(k: int) -> list[tuple[int, int]]:
    """Consecutive groups of :data:`GROUP` blocks (a short last group joins the one before)."""
    out = [(g, min(k, g + GROUP)) for g in range(0, k, GROUP)]
    if len(out) > 1 and out[-1][1] - out[-1][0] < (GROUP + 1) // 2:
        out[-2:] = [(out[-2][0], k)]
    return out


def _tau(x: FloatArray) -> float:
    """Integrated correlation time [samples] of one series; batch means above 2¹⁶ samples."""
    q = max(1, math.ceil(len(x) / 65536))
    if q > 1:
        m = len(x) // q
        x = x[: m * q].reshape(m, q).mean(axis=1)
    return float(q * stats.correlation_times(x, debias=True))


def _running_median(v: FloatArray, half: int) -> FloatArray:
    k = len(v)
    if k == 0:
        return v.copy()
    pad = np.pad(v, half, mode="edge")
    win = np.lib.stride_tricks.sliding_window_view(pad, 2 * half + 1)
    return np.asarray(np.median(win, axis=1), dtype=np.float64)


# -- over-dispersion and the null distribution
# ---------------------------------------------------------------
@dataclass
class _Seq:
    """One channel's block statistics over all runs, concatenated (``run`` numbers the runs)."""

    run: IntArray
    lv: FloatArray  # ln v_k (−∞ guarded)
    lv_var: FloatArray  # model variance of ln v_k: ψ′(ν_k/2)
    mean: FloatArray
    s2: FloatArray
    nu: FloatArray
    var: FloatArray

    @classmethod
    def of(cls, runs: list[_Run], address: str) -> _Seq:
        bl = [r.blocks[address] for r in runs]
        run = np.concatenate([np.full(len(b.n), i, dtype=np.int64) for i, b in enumerate(bl)])
        var = np.concatenate([b.var for b in bl])
        nu = np.concatenate([b.nu for b in bl])
        v = np.maximum(var, _tiny(var))
        return cls(run, np.log(v), scipy.special.polygamma(1, nu / 2.0),
                   np.concatenate([b.mean for b in bl]), np.concatenate([b.s2 for b in bl]), nu, var)


def _phi(x: FloatArray, model_var: FloatArray, run: IntArray, lags: tuple[int, ...] = (1,)
         ) -> FloatArray:
    """Over-dispersion factors ≥ 1 along the last axis (module notes, step 3).

    ``x`` [..., K] block statistics, ``model_var`` their model variances, ``run`` [K] the run of
    each block (pairs across runs are not used). z_k = (x_{k+L} − x_k)/√(var_k + var_{k+L}) for
    each lag L; the factor is the mean of the smallest 90 % of z², over that mean for a unit
    normal z, and at least 1 (the largest over the lags given).
    """
    out = np.ones(x.shape[:-1])
    for lag in lags:
        same = run[lag:] == run[:-lag]
        if np.count_nonzero(same) < 3:
            continue
        d = np.abs(x[..., lag:] - x[..., :-lag])[..., same]
        sd = np.sqrt(model_var[..., lag:] + model_var[..., :-lag])[..., same]
        with np.errstate(divide="ignore", invalid="ignore"):
            z = np.where(sd > 0, d / np.where(sd > 0, sd, 1.0), 0.0)
        z2 = np.sort(z * z, axis=-1)
        keep = max(1, int(0.9 * z2.shape[-1]))
        out = np.maximum(out, z2[..., :keep].mean(axis=-1) / _TRIM90)
    return out


def _single_change_lr(nu: FloatArray, v: FloatArray, w: FloatArray, m: FloatArray) -> FloatArray:
    """Largest single-change likelihood ratio along the last axis, variance and mean apart.

    Arrays [..., K] of one run: ν′ (dof after over-dispersion), v, w = 1/s² (after it) and the
    block means. Returns [..., 2]: the maxima over the K − 1 positions of the gamma LR of the
    variances and of the Gaussian LR of the means.
    """
    k = nu.shape[-1]
    if k < 2:
        return np.zeros((*nu.shape[:-1], 2))

    def cs(a: FloatArray) -> FloatArray:
        return np.cumsum(a, axis=-1)

    m = m - np.median(m, axis=-1, keepdims=True)
    c_nu, c_nuv, c_w, c_wm, c_wm2 = cs(nu), cs(nu * v), cs(w), cs(w * m), cs(w * m * m)

    def cost_v(a_nu: FloatArray, a_nuv: FloatArray) -> FloatArray:
        return np.asarray(a_nu * np.log(a_nuv / a_nu), dtype=np.float64)

    def cost_m(a_w: FloatArray, a_wm: FloatArray, a_wm2: FloatArray) -> FloatArray:
        return np.asarray(np.maximum(a_wm2 - a_wm * a_wm / a_w, 0.0), dtype=np.float64)

    tot = [a[..., -1:] for a in (c_nu, c_nuv, c_w, c_wm, c_wm2)]
    left = [a[..., :-1] for a in (c_nu, c_nuv, c_w, c_wm, c_wm2)]
    right = [t - lf for t, lf in zip(tot, left, strict=True)]
    lr_v = cost_v(tot[0], tot[1]) - cost_v(left[0], left[1]) - cost_v(right[0], right[1])
    lr_m = (cost_m(tot[2], tot[3], tot[4]) - cost_m(left[2], left[3], left[4])
            - cost_m(right[2], right[3], right[4]))
    return np.stack([lr_v.max(axis=-1), lr_m.max(axis=-1)], axis=-1)


def _null_threshold(seqs: list[_Seq], phis: list[tuple[float, float]], alpha: float,
                    simulations: int, seed: int = 0) -> tuple[float, FloatArray]:
    """The (1 − α) quantile of the largest single-change LR in records simulated without change.

    A parametric bootstrap of the whole test (module notes, step 4): each simulated record has the
    observed blocks' degrees of freedom and mean noise (times the fitted over-dispersion factors)
    and no change; its over-dispersion factors are estimated again, as for the record, and its
    statistic is the largest likelihood ratio over positions, channels and the two components. So
    the threshold holds the false-alarm rate α however few blocks there are, and for all the
    positions a change could be put at. Returns the threshold and the simulated maxima.
    """
    run = seqs[0].run
    k_tot = len(run)
    rng = np.random.default_rng(seed)
    starts = np.flatnonzero(np.r_[True, run[1:] != run[:-1]])
    ends = np.r_[starts[1:], k_tot]
    out = np.empty(simulations)
    chunk = max(1, min(simulations, 2_000_000 // max(k_tot, 1) // max(len(seqs), 1)))
    done = 0
    while done < simulations:
        p = min(chunk, simulations - done)
        best = np.zeros(p)
        for sq, (phi_v, phi_m) in zip(seqs, phis, strict=True):
            shape = sq.nu / (2.0 * phi_v)
            v = rng.gamma(shape, 1.0 / shape, size=(p, k_tot))
            v = np.maximum(v, 1e-300)
            m = rng.standard_normal((p, k_tot)) * np.sqrt(sq.s2 * phi_m)
            fv = _phi(np.log(v), np.broadcast_to(sq.lv_var, (p, k_tot)), run)[:, None]
            fm = _phi(m, np.broadcast_to(sq.s2, (p, k_tot)), run)[:, None]
            nu = sq.nu / fv
            w = 1.0 / np.maximum(sq.s2 * fm, _tiny(sq.s2))
            for a, b in zip(starts, ends, strict=True):
                lr = _single_change_lr(nu[:, a:b], v[:, a:b], w[:, a:b], m[:, a:b])
                best = np.maximum(best, lr.max(axis=-1))
        out[done:done + p] = best
        done += p
    q = float(np.quantile(out, 1.0 - alpha, method="higher")) if simulations else math.inf
    return q, out


# -- costs
# -------------------------------------------------------------------------------------------
@dataclass
class _Sums:
    """Cumulative sums of one channel's block statistics over a run, for O(1) stretch costs."""

    nu: FloatArray
    nuv: FloatArray
    w: FloatArray
    wm: FloatArray
    wm2: FloatArray

    @classmethod
    def of(cls, b: _Blocks, phi_v: float, phi_m: float) -> _Sums:
        nu = b.nu / phi_v
        v = np.maximum(b.var, _tiny(b.var))
        w = 1.0 / np.maximum(b.s2 * phi_m, _tiny(b.s2))
        m = b.mean - (float(np.median(b.mean)) if len(b.mean) else 0.0)

        def cs(a: FloatArray) -> FloatArray:
            return np.concatenate([[0.0], np.cumsum(a)])

        return cls(cs(nu), cs(nu * v), cs(w), cs(w * m), cs(w * m * m))

    def parts(self, i: npt.ArrayLike, j: int) -> tuple[FloatArray, FloatArray]:
        """Variance and mean costs of blocks i … j−1 (−2 log-likelihood, up to constants)."""
        ii = np.asarray(i)
        nu = self.nu[j] - self.nu[ii]
        nuv = self.nuv[j] - self.nuv[ii]
        w = self.w[j] - self.w[ii]
        wm = self.wm[j] - self.wm[ii]
        wm2 = self.wm2[j] - self.wm2[ii]
        cv = nu * np.log(nuv / nu)
        cm = np.maximum(wm2 - wm * wm / w, 0.0)
        return cv, cm

    def level(self, i: int, j: int) -> tuple[float, float, float]:
        """(pooled variance, weighted mean offset, N = Σν) of blocks i … j−1."""
        nu = self.nu[j] - self.nu[i]
        return (float((self.nuv[j] - self.nuv[i]) / nu),
                float((self.wm[j] - self.wm[i]) / (self.w[j] - self.w[i])), float(nu))


def _tiny(a: FloatArray) -> float:
    pos = a[a > 0]
    return float(pos.min()) * 1e-12 if len(pos) else 1e-300


def _pelt(sums: list[_Sums], k: int, beta: float) -> list[int]:
    """Optimal change positions (block indices 1 … k−1) for the summed costs and penalty β."""
    f = np.empty(k + 1)
    f[0] = -beta
    last = np.zeros(k + 1, dtype=np.int64)
    cand = np.array([0], dtype=np.int64)
    for j in range(1, k + 1):
        cost = np.zeros(len(cand))
        for s in sums:
            cv, cm = s.parts(cand, j)
            cost += cv + cm
        tot = f[cand] + cost + beta
        best = int(np.argmin(tot))
        f[j], last[j] = tot[best], cand[best]
        cand = np.append(cand[f[cand] + cost <= f[j]], j)
    out: list[int] = []
    j = k
    while j > 0:
        j = int(last[j])
        if j > 0:
            out.append(j)
    return sorted(out)


# -- the rule
# ----------------------------------------------------------------------------------------
def find_stationary(
    t: npt.ArrayLike,
    x: npt.ArrayLike,
    n: int | None,
    *,
    unit: str = "",
    block_s: float | None = None,
    min_duration_s: float | None = None,
    mean_tol: float | None = None,
    var_tol: float | None = None,
    trend_tol: float | None = None,
    false_alarm: float | None = None,
    max_gap_s: float | None = None,
    highpass_hz: float | None = None,
) -> tuple[list[Segment], dict[str, Any]]:
    """The ``n`` longest stationary stretches of one record ``x(t)`` (rule in the module notes).

    Parameters
    ----------
    t : array_like
        Sample times [s] (from the trial's first sample).
    x : array_like
        Samples [``unit``, SI]; NaN samples are dropped.
    n : int or None
        How many stretches to return; ``None``: every accepted one.
    unit : str
        The samples' SI unit (named in ``info``, degrees in the reasons for ``rad``); a ``rad``
        record that wraps (:func:`trialkit.stats.wraps`) is unwrapped first.
    block_s : float, optional
        Block length [s]; default 60 s, or half ``min_duration_s`` if shorter.
    min_duration_s : float, optional
        Shortest accepted stretch [s]; default min(600 s, a tenth of the record).
    mean_tol : float, optional
        A mean shift ends a stretch from this many standard deviations of the quieter side [σ]
        (0.5).
    var_tol : float, optional
        A variance change ends a stretch from this factor (1.5); also the largest variance drift
        over an accepted stretch.
    trend_tol : float, optional
        Largest drift of the mean over an accepted stretch [σ of the stretch] (0.5).
    false_alarm : float, optional
        Probability bound α of a false change in a stationary record (0.01).
    max_gap_s : float, optional
        Longest dropout bridged [s]; a longer one ends a stretch (default a quarter block).
    highpass_hz : float, optional
        Judge only the record above this frequency [Hz] (zero-phase 4th-order Butterworth):
        the sea's wave band, without the slow motions (a towed body's slow pitch, periods of
        minutes) whose variance a few minutes cannot measure and whose level the sea state hardly
        sets. Default: the record as it is.

    Returns
    -------
    segments, info
        Accepted segments ``A1 …`` in time order [s]; ``info`` with ``requested``, the ``rule``
        (its settings and derived thresholds), every candidate (``t0``, ``t1``, ``duration_s``
        [s], ``ended_by``, ``change``, ``accepted``, ``reason``), ``found`` and, when fewer than
        asked or none, a ``note`` saying why.
    """
    opts = {"block_s": block_s, "min_duration_s": min_duration_s, "mean_tol": mean_tol,
            "var_tol": var_tol, "trend_tol": trend_tol, "false_alarm": false_alarm,
            "max_gap_s": max_gap_s, "highpass_hz": highpass_hz}
    return _find([("x", t, x)], n, opts, {"x": unit}, single=True)


def find_common_stationary(channels: Sequence[tuple[str, npt.ArrayLike, npt.ArrayLike]],
                           n: int | None, opts: Mapping[str, Any] | None = None, *,
                           units: Mapping[str, str] | None = None
                           ) -> tuple[list[Segment], dict[str, Any]]:
    """The ``n`` longest stretches stationary in every channel at once (module notes).

    Parameters
    ----------
    channels : sequence of (str, array_like, array_like)
        Per channel: its address, sample times [s from the trial's first sample] and samples (SI).
    n : int or None
        How many stretches to return; ``None``: every accepted one.
    opts : mapping, optional
        Settings of the rule (keywords of :func:`find_stationary`: ``block_s`` [s],
        ``min_duration_s`` [s], ``mean_tol`` [σ], ``var_tol``, ``trend_tol`` [σ], ``false_alarm``,
        ``max_gap_s`` [s], ``highpass_hz`` [Hz]); an unknown or non-positive one is an
        :class:`~trialkit.errors.InputError` naming it as its parameter.
    units : mapping of str to str, optional
        SI unit per address (``rad`` channels are shown in degrees in the reasons, and unwrapped
        when they wrap).

    Returns
    -------
    segments, info
        As :func:`find_stationary`; ``info`` also holds ``channel`` (the addresses joined by ∩)
        and ``per_channel`` (each channel's unit, block noise and over-dispersion factors).
    """
    return _find(list(channels), n, dict(opts or {}), dict(units or {}), single=len(channels) == 1)


def _find(channels: list[tuple[str, npt.ArrayLike, npt.ArrayLike]], n: int | None,
          opts: dict[str, Any], unit_of: dict[str, str], *, single: bool
          ) -> tuple[list[Segment], dict[str, Any]]:
    if n is not None and n < 1:
        raise InputError(None, f"n {n!r}", "expected a positive number of stretches", parameter="n")
    if not channels:
        raise InputError(None, "channels", "expected at least one channel", parameter="channel")
    chans = [_channel(a, t, x, unit_of.get(a, "")) for a, t, x in channels]
    addrs = [c.address for c in chans]
    info: dict[str, Any] = {"requested": n, "candidates": [], "found": 0}
    if not single:
        info["channel"] = " ∩ ".join(addrs)
    elif addrs[0] != "x":
        info["channel"] = addrs[0]
    few = [c.address for c in chans if len(c.t) < 2]
    spans = [(float(c.t[0]), float(c.t[-1])) for c in chans if len(c.t) >= 2]
    span = (min(b for _, b in spans) - max(a for a, _ in spans)) if spans and not few else 0.0
    rule = _settings(opts, max(span, 0.0))
    info["rule"] = {"text": RULE_TEXT, **rule}
    if rule["highpass_hz"] > 0 and not few:
        chans = [_highpassed(c, rule["highpass_hz"], rule["max_gap_s"]) for c in chans]
    if few:
        info["note"] = ("no candidates: " + ", ".join(few)
                        + " has fewer than two finite samples" if not single
                        else "no candidates: fewer than two finite samples")
        return [], info
    if span <= 0:
        info["note"] = "no candidates: the channels share no time (their records do not overlap)"
        return [], info
    block_s = rule["block_s"]
    runs, short = _runs(chans, block_s, rule["max_gap_s"], single)
    for r in runs:
        for ch in chans:
            r.blocks[ch.address] = _block_stats(ch, r.edges)
    per: dict[str, dict[str, Any]] = {ch.address: {"unit": ch.unit, "unwrapped": ch.unwrapped,
                                                   "blocks": 0} for ch in chans}
    sums_by_run: list[list[_Sums]] = [[] for _ in runs]
    seqs = [_Seq.of(runs, ch.address) for ch in chans] if runs else []
    for ch, sq in zip(chans if seqs else [], seqs, strict=True):
        phi_v = float(_phi(sq.lv, sq.lv_var, sq.run))
        phi_m = float(_phi(sq.mean, sq.s2, sq.run))
        per[ch.address] = {
            "unit": ch.unit, "unwrapped": ch.unwrapped, "blocks": len(sq.nu),
            "block_variance_dof_median": float(np.median(sq.nu)),
            "block_mean_se_median": float(np.sqrt(np.median(sq.s2))),
            "overdispersion_variance": phi_v, "overdispersion_mean": phi_m}
        for i, r in enumerate(runs):
            sums_by_run[i].append(_Sums.of(r.blocks[ch.address], phi_v, phi_m))
    n_ch = len(chans)
    alpha = rule["false_alarm"]
    n_perm = SIMULATIONS
    phis = [(per[ch.address].get("overdispersion_variance", 1.0),
             per[ch.address].get("overdispersion_mean", 1.0)) for ch in chans]
    beta = _null_threshold(seqs, phis, alpha, n_perm, SEED)[0] if seqs else math.inf
    z_trend = float(scipy.stats.norm.isf(alpha / (4 * n_ch)))
    info["rule"].update(threshold=beta if math.isfinite(beta) else None, simulations=n_perm,
                        trend_z=z_trend)
    info["per_channel"] = per
    cands: list[dict[str, Any]] = []
    for a, b, label in short:
        cands.append({"t0": a, "t1": b, "duration_s": b - a, "ended_by": label, "change": None,
                      "_short": True})
    for r, sums in zip(runs, sums_by_run, strict=True):
        k = len(r.edges) - 1
        cps = _pelt(sums, k, beta)
        bounds, changes = _merge(sums, [0, *cps, k], beta, rule, chans, single)
        for s_i in range(len(bounds) - 1):
            i, j = bounds[s_i], bounds[s_i + 1]
            t0 = float(r.edges[i])
            t1 = _last_sample_before(chans[0].t, float(r.edges[j])) if j < k else r.t1
            change = changes[s_i] if s_i < len(changes) else None
            ended = change["ended_by"] if change else r.ended_by
            c: dict[str, Any] = {"t0": t0, "t1": t1, "duration_s": t1 - t0, "ended_by": ended,
                                 "change": change, "blocks": j - i}
            if r.bridged:
                c["bridged_gaps"] = r.bridged
            c["channels"] = {}
            for ch, s in zip(chans, sums, strict=True):
                v, _, _ = s.level(i, j)
                blk = r.blocks[ch.address]
                w = 1.0 / np.maximum(blk.s2[i:j], _tiny(blk.s2))
                mean = float(np.sum(w * blk.mean[i:j]) / np.sum(w))
                if ch.unwrapped:
                    mean = math.remainder(mean, 2.0 * math.pi)
                c["channels"][ch.address] = {"unit": ch.unit, "mean": mean, "std": math.sqrt(v)}
            c["_trend"] = _trend(r, i, j, chans, per, rule, z_trend, single)
            cands.append(c)
    cands.sort(key=lambda c: c["t0"])
    min_d = rule["min_duration_s"]
    for c in cands:
        trend = c.pop("_trend", None)
        if c.pop("_short", False):
            c["accepted"], c["reason"] = False, (
                f"shorter than one block of {block_s:g} s ({c['duration_s']:.1f} s)")
            continue
        if c["duration_s"] < min_d:
            c["accepted"], c["reason"] = False, (
                f"shorter than {min_d:.0f} s ({c['duration_s']:.0f} s)")
            continue
        if trend:
            c["trend"] = trend["values"]
            c["accepted"], c["reason"] = False, trend["reason"]
            continue
        c["accepted"], c["reason"] = True, "stationary" if single else "stationary in every channel"
    ok = sorted((c for c in cands if c["accepted"]), key=lambda c: -c["duration_s"])
    keep = ok if n is None else ok[:n]
    for c in ok[len(keep):]:
        c["accepted"], c["reason"] = False, f"stationary, but not among the {n} longest"
    segs: list[Segment] = []
    for i, c in enumerate(sorted(keep, key=lambda c: c["t0"]), 1):
        c["name"] = f"A{i}"
        segs.append(Segment(f"A{i}", c["t0"], c["t1"]))
    info["candidates"] = cands
    info["found"] = len(segs)
    if not cands:
        info["note"] = (f"no candidates: the {span:.1f} s record has no stretch of one block "
                        f"({block_s:g} s) without a gap longer than {rule['max_gap_s']:g} s")
    elif n is not None and len(segs) < n:
        why = _rejections(cands)
        info["note"] = (f"only {len(segs)} of {n} requested stationary stretches found"
                        + ("" if single else " (stationary in every channel)")
                        + (f"; the other candidates: {why}" if why else ""))
    elif not segs:
        info["note"] = f"no stationary stretch: {_rejections(cands)}"
    return segs, info


def _rejections(cands: list[dict[str, Any]]) -> str:
    """The rejected candidates counted by reason ("2 shorter than 180 s, 1 with a trend")."""
    counts: dict[str, int] = {}
    for c in cands:
        if c["accepted"]:
            continue
        r = c["reason"]
        key = ("shorter than " + r.split("shorter than ")[1].split(" (")[0]
               if r.startswith("shorter than") else "with a trend" if r.startswith("trend")
               else r)
        counts[key] = counts.get(key, 0) + 1
    return ", ".join(f"{k} {v}" if k.startswith("stationary") else f"{v} {k}"
                     for k, v in counts.items())


def _last_sample_before(t: FloatArray, edge: float) -> float:
    i = int(np.searchsorted(t, edge, side="left")) - 1
    return float(t[max(i, 0)])


# -- materiality and merging (step 5)
# ----------------------------------------------------------------
def _boundary(sums: list[_Sums], i: int, j: int, k: int, beta1: float, rule: Mapping[str, float],
              chans: list[_Channel], single: bool) -> dict[str, Any]:
    """Test the boundary at block j between stretches i … j−1 and j … k−1 (module notes, step 5)."""
    best: dict[str, Any] | None = None
    top = 0.0
    for ch, s in zip(chans, sums, strict=True):
        cv_a, cm_a = s.parts([i], j)
        cv_b, cm_b = s.parts([j], k)
        cv_u, cm_u = s.parts([i], k)
        lr_v = float(cv_u[0] - cv_a[0] - cv_b[0])
        lr_m = float(cm_u[0] - cm_a[0] - cm_b[0])
        va, ma, _ = s.level(i, j)
        vb, mb, _ = s.level(j, k)
        ratio = vb / va if va > 0 else math.inf
        sd = math.sqrt(min(va, vb))
        shift = mb - ma
        material_v = max(ratio, 1.0 / ratio if ratio > 0 else math.inf) >= rule["var_tol"]
        material_m = abs(shift) >= rule["mean_tol"] * sd
        top = max(top, lr_v, lr_m)
        for kind, lr, material in (("variance change", lr_v, material_v),
                                   ("mean shift", lr_m, material_m)):
            if material and lr >= beta1 and (best is None or lr > best["lr"]):
                f, du = units.display_scale(ch.unit)
                if kind == "variance change":
                    sq = f"{du}²" if du else ""
                    detail = (f"variance ×{ratio:.3g}: {va * f * f:.3g} → {vb * f * f:.3g}"
                              f"{' ' + sq if sq else ''}")
                else:
                    detail = (f"mean {shift * f:+.3g}{' ' + du if du else ''} "
                              f"({abs(shift) / sd:.2g} σ)" if sd > 0 else
                              f"mean {shift * f:+.3g}{' ' + du if du else ''}")
                best = {"ended_by": kind if single else f"{kind} in {ch.address}",
                        "channel": ch.address, "kind": kind, "unit": ch.unit,
                        "variance_before": va, "variance_after": vb, "variance_ratio": ratio,
                        "mean_shift": shift, "lr": lr, "threshold": beta1, "detail": detail}
    if best is None:
        return {"kept": False, "strength": top}
    return {"kept": True, "strength": best["lr"], **best}


def _merge(sums: list[_Sums], bounds: list[int], beta1: float, rule: Mapping[str, float],
           chans: list[_Channel], single: bool) -> tuple[list[int], list[dict[str, Any]]]:
    """Drop the boundaries that fail step 5, the weakest first; the kept ones' changes."""
    bounds = list(bounds)
    while True:
        tests = [_boundary(sums, bounds[q - 1], bounds[q], bounds[q + 1], beta1, rule, chans, single)
                 for q in range(1, len(bounds) - 1)]
        failing = [(t["strength"], q) for q, t in enumerate(tests, 1) if not t["kept"]]
        if not failing:
            break
        _, q = min(failing)
        del bounds[q]
    changes = []
    for t in tests:
        t.pop("kept")
        t.pop("strength")
        changes.append(t)
    return bounds, changes


# -- within a stretch (step 6)
# -----------------------------------------------------------------------
def _wls_slope(x: FloatArray, y: FloatArray, var: FloatArray) -> tuple[float, float]:
    w = 1.0 / var
    xm = float(np.sum(w * x) / np.sum(w))
    sxx = float(np.sum(w * (x - xm) ** 2))
    if sxx <= 0:
        return 0.0, math.inf
    ym = float(np.sum(w * y) / np.sum(w))
    return float(np.sum(w * (x - xm) * (y - ym)) / sxx), 1.0 / math.sqrt(sxx)


def _trend(r: _Run, i: int, j: int, chans: list[_Channel], per: Mapping[str, Mapping[str, Any]],
           rule: Mapping[str, float], z_crit: float, single: bool) -> dict[str, Any] | None:
    """The first channel whose mean or variance drifts materially and significantly, or None."""
    if j - i < 3:
        return None
    mid = 0.5 * (r.edges[i:j] + r.edges[i + 1:j + 1])
    dur = float(r.edges[j] - r.edges[i])
    for ch in chans:
        b = r.blocks[ch.address]
        phi_v = per[ch.address]["overdispersion_variance"]
        phi_m = per[ch.address]["overdispersion_mean"]
        nu = b.nu[i:j] / phi_v
        v = b.var[i:j]
        pooled = float(np.sum(nu * v) / np.sum(nu))
        sd = math.sqrt(pooled)
        where = "" if single else f" in {ch.address}"
        f, du = units.display_scale(ch.unit)
        slope, se = _wls_slope(mid, b.mean[i:j], np.maximum(b.s2[i:j] * phi_m, _tiny(b.s2)))
        drift = slope * dur
        if sd > 0 and abs(drift) >= rule["trend_tol"] * sd and abs(slope) >= z_crit * se:
            return {"values": {"channel": ch.address, "unit": ch.unit, "mean_drift": drift,
                               "mean_drift_sigma": abs(drift) / sd, "z": abs(slope) / se},
                    "reason": (f"trend{where}: the mean drifts by {drift * f:+.3g}"
                               f"{' ' + du if du else ''} over the stretch ({abs(drift) / sd:.2g} σ, "
                               f"{abs(slope) / se:.1f} standard errors)")}
        pos = v > 0
        if np.count_nonzero(pos) >= 3:
            lv = np.log(v[pos]) - (scipy.special.digamma(nu[pos] / 2) - np.log(nu[pos] / 2))
            s_v, se_v = _wls_slope(mid[pos], lv, scipy.special.polygamma(1, nu[pos] / 2))
            growth = math.exp(s_v * dur)
            if max(growth, 1 / growth) >= rule["var_tol"] ** 2 and abs(s_v) >= z_crit * se_v:
                return {"values": {"channel": ch.address, "unit": ch.unit,
                                   "variance_growth": growth, "z": abs(s_v) / se_v},
                        "reason": (f"trend{where}: the variance changes ×{growth:.3g} over the "
                                   f"stretch ({abs(s_v) / se_v:.1f} standard errors)")}
    return None


def intersect(a: list[tuple[float, float, str]], b: list[tuple[float, float, str]]
              ) -> list[tuple[float, float, str]]:
    """Intersection of two sorted lists of disjoint intervals.

    Parameters
    ----------
    a, b : list of (float, float, str)
        Intervals ``(t0 [s], t1 [s], what ends it)``, sorted and disjoint.

    Returns
    -------
    list of (float, float, str)
        The overlaps, sorted; each piece keeps the label of the interval that ends first.
    """
    out: list[tuple[float, float, str]] = []
    i = j = 0
    while i < len(a) and j < len(b):
        lo, hi = max(a[i][0], b[j][0]), min(a[i][1], b[j][1])
        if hi > lo:
            out.append((lo, hi, a[i][2] if a[i][1] <= b[j][1] else b[j][2]))
        if a[i][1] < b[j][1]:
            i += 1
        else:
            j += 1
    return out


RULE_TEXT = ("blocks of block_s per gap-free run (dropouts up to max_gap_s bridged); per block the "
             "mean and the variance with their noise from the series' own correlation time (groups "
             "of 10 blocks), scaled up where the record's block-to-block scatter is wider; change "
             "points by PELT on the gamma likelihood of the block variances and the Gaussian "
             "likelihood of the block means, all channels together, with the penalty the "
             "(1 - false_alarm) quantile of the largest single-change likelihood ratio in records "
             "simulated without change; a change is kept only when a channel's variance changes by "
             "var_tol x or its mean by mean_tol sigma, with that likelihood ratio; a stretch is "
             "rejected for a significant drift of its mean beyond trend_tol sigma or of its "
             "variance beyond var_tol^2 x, or when shorter than min_duration_s; the n longest are "
             "kept")


__all__ = ["DEFAULTS", "RULE_TEXT", "find_common_stationary", "find_stationary", "intersect"]
