"""Welch PSD, dominant frequency, harmonics, transfer and attenuation against known signals."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from trialkit import spectral
from trialkit.spectral import (
    SpectrumError,
    attenuation_db,
    dominant_frequency,
    harmonics,
    transfer,
    welch_psd,
)


@pytest.mark.parametrize("detrend", ["linear", "constant", None])
@pytest.mark.parametrize("window", ["hann", "hamming"])
@pytest.mark.parametrize("overlap", [0.0, 0.5, 0.75])
def test_matches_scipy_welch(detrend, window, overlap):
    rng = np.random.default_rng(1)
    x = rng.standard_normal(10_000) + np.linspace(0, 3, 10_000)
    p = welch_psd(x, 50.0, segment_s=20.48, overlap=overlap, window=window, detrend=detrend)
    f, ref = scipy.signal.welch(x, 50.0, window=window, nperseg=p.nperseg,
                                noverlap=int(overlap * p.nperseg), detrend=detrend or False)
    np.testing.assert_allclose(p.f, f)
    np.testing.assert_allclose(p.pxx, ref, rtol=1e-9, atol=1e-12 * ref.max())
    assert p.df == pytest.approx(50.0 / p.nperseg)


def test_default_window_rule():
    assert spectral.default_nperseg(2304, 1.28) == 256  # a Waverider half hour: 200 s, 0.005 Hz
    assert spectral.default_nperseg(360_000, 100.0) == 32768  # an hour at 100 Hz, capped at 600 s
    assert spectral.default_nperseg(1000, 100.0) == 64


def test_too_short_and_nonfinite():
    with pytest.raises(SpectrumError, match="shorter than the PSD window"):
        welch_psd(np.zeros(100), 10.0, segment_s=20.0)
    with pytest.raises(SpectrumError, match="non-finite"):
        welch_psd(np.array([0.0, np.nan] * 100), 10.0)


def test_sum_of_sinusoids_frequencies_and_variance():
    fs = 20.0
    rng = np.random.default_rng(7)
    t = np.arange(0, 3600, 1 / fs)
    comps = [(0.123, 1.0), (0.37, 0.4), (1.31, 0.2)]
    x = sum(a * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.28)) for f, a in comps)
    noise_sd = 0.05
    x = x + noise_sd * rng.standard_normal(len(t))
    p = welch_psd(x, fs, segment_s=200.0)
    fd, res = dominant_frequency(p.f, p.pxx)
    assert res == pytest.approx(p.df)
    assert abs(fd - 0.123) < res
    for f0, a in comps:
        fk, _ = dominant_frequency(p.f, p.pxx, fmin=f0 - 0.02, fmax=f0 + 0.02)
        assert abs(fk - f0) < p.df
        # each line's power within 2 % of A²/2
        assert spectral.band_power(p.f, p.pxx, f0) == pytest.approx(a * a / 2, rel=0.02)
    expected_var = sum(a * a / 2 for _, a in comps) + noise_sd**2
    assert p.variance() == pytest.approx(expected_var, rel=0.02)


def test_harmonics_shares():
    fs = 10.0
    t = np.arange(0, 2000, 1 / fs)
    f0 = 0.25
    x = np.sin(2 * np.pi * f0 * t) + 0.5 * np.sin(2 * np.pi * 2 * f0 * t) + 0.1 * np.sin(
        2 * np.pi * 3 * f0 * t)
    p = welch_psd(x, fs, segment_s=100.0)
    h = harmonics(p.f, p.pxx, f0, n=4)
    assert [r["order"] for r in h] == [1, 2, 3, 4]
    total = 0.5 + 0.125 + 0.005
    for r, a in zip(h[:3], [1.0, 0.5, 0.1], strict=True):
        assert r["power"] == pytest.approx(a * a / 2, rel=0.01)
        assert r["share"] == pytest.approx(a * a / 2 / total, rel=0.01)
        assert abs(r["peak_frequency_hz"] - r["frequency_hz"]) < p.df
    assert h[3]["share"] < 1e-6


@settings(max_examples=25, deadline=None)
@given(
    n=st.integers(min_value=256, max_value=20_000),
    fs=st.floats(min_value=1.0, max_value=200.0),
    seed=st.integers(0, 2**31 - 1),
    trend=st.floats(-10, 10),
)
def test_parseval_detrended_variance(n, fs, seed, trend):
    """∑P·Δf over the whole spectrum equals the variance of the detrended record (rectangular
    window, no overlap: exact; a Hann window with 50 % overlap agrees on average, checked below)."""
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(n) + trend * np.arange(n) / n
    nper = spectral.default_nperseg(n, fs)
    p = welch_psd(x, fs, segment_s=nper / fs, overlap=0.0, window="boxcar")
    nfr = n // nper
    fr = x[: nfr * nper].reshape(nfr, nper)
    det = scipy.signal.detrend(fr, axis=1, type="linear")
    assert p.variance() == pytest.approx(float(np.mean(det**2)), rel=1e-9)


def test_parseval_hann_long_record():
    rng = np.random.default_rng(3)
    x = np.cumsum(rng.standard_normal(200_000)) * 0.01 + rng.standard_normal(200_000)
    p = welch_psd(x, 100.0, segment_s=40.96)
    det = scipy.signal.detrend(x[: len(x) // 4096 * 4096].reshape(-1, 4096), axis=1)
    assert p.variance() == pytest.approx(float(np.mean(det**2)), rel=0.02)


@settings(max_examples=30, deadline=None)
@given(f0=st.floats(min_value=0.05, max_value=4.0), phase=st.floats(0, 6.28),
       amp=st.floats(min_value=1e-3, max_value=1e3))
def test_tone_frequency_within_one_bin(f0, phase, amp):
    fs = 10.0
    t = np.arange(0, 600, 1 / fs)
    x = amp * np.sin(2 * np.pi * f0 * t + phase)
    p = welch_psd(x, fs, segment_s=60.0)
    fd, res = dominant_frequency(p.f, p.pxx)
    assert abs(fd - f0) < 0.25 * res  # the log-parabola puts a Hann-windowed tone well inside a bin
    assert p.variance() == pytest.approx(amp * amp / 2, rel=0.02)


def test_transfer_linear_system_and_pure_tone_pitfall():
    fs = 20.0
    rng = np.random.default_rng(11)
    n = 40_000
    x = rng.standard_normal(n)
    b, a = scipy.signal.butter(2, 1.0, fs=fs)
    y = scipy.signal.lfilter(b, a, x) + 0.01 * rng.standard_normal(n)
    tr = transfer(x, y, fs, segment_s=51.2)
    _, h = scipy.signal.freqz(b, a, worN=tr.f, fs=fs)
    good = tr.valid & (tr.f < 0.8)
    assert good.sum() > 20
    np.testing.assert_allclose(tr.h1_sq[good], np.abs(h[good]) ** 2, rtol=0.15)
    np.testing.assert_allclose(tr.s_ratio[good], np.abs(h[good]) ** 2, rtol=0.15)
    assert np.all(tr.coherence[good] > 0.9)
    np.testing.assert_allclose(tr.h1_sq, tr.coherence * tr.s_ratio, rtol=1e-9, equal_nan=True)

    # pure-tone input: the output's harmonics must not be reported as valid "S >> 1" bins
    t = np.arange(0, 400, 1 / fs)
    xin = np.sin(2 * np.pi * 0.25 * t)
    yout = 0.03 * xin + 0.02 * xin**2 + 1e-4 * rng.standard_normal(len(t))
    tr = transfer(xin, yout, fs, segment_s=40.0)
    k2 = int(np.argmin(np.abs(tr.f - 0.5)))
    assert tr.s_ratio[k2] > 1.0  # the artefact is there in the raw ratio ...
    assert not tr.valid[k2]  # ... and masked
    k1 = int(np.argmin(np.abs(tr.f - 0.25)))
    assert tr.valid[k1]


def test_attenuation_db():
    fs = 10.0
    t = np.arange(0, 1000, 1 / fs)
    xin = np.sin(2 * np.pi * 0.25 * t)
    for gain_db in [10.0, 27.5, 40.0]:
        g = 10 ** (-gain_db / 20)
        xout = g * np.sin(2 * np.pi * 0.25 * t + 1.0)
        assert attenuation_db(xin, xout, fs, 0.25) == pytest.approx(gain_db, abs=1e-6)
        assert attenuation_db(xin, xout, fs, 0.25, method="bin") == pytest.approx(gain_db, abs=1e-3)
    # off-bin frequency: band power is insensitive to scalloping
    f0 = 0.2537
    xin = np.sin(2 * np.pi * f0 * t)
    assert attenuation_db(xin, 0.1 * np.sin(2 * np.pi * f0 * t + 2), fs, f0) == pytest.approx(
        20.0, abs=0.01)
    assert math.isinf(attenuation_db(xin, np.zeros_like(xin), fs, f0))


def test_harmonic_bands_never_overlap():
    """With f0 below four bins the ±2-bin bands would overlap; shares must still sum to <= 1."""
    fs = 10.0
    t = np.arange(0, 600, 1 / fs)
    x = np.sin(2 * np.pi * 0.04 * t) + np.random.default_rng(0).standard_normal(len(t)) * 0.3
    p = welch_psd(x, fs, segment_s=51.2)  # Δf ≈ 0.0195 Hz, f0 ≈ 2 bins
    h = harmonics(p.f, p.pxx, 0.04, n=5)
    assert sum(r["share"] for r in h) <= 1.0 + 1e-9
    assert h[0]["share"] > 0.5


@pytest.mark.parametrize(("window", "overlap"), [("boxcar", 0.0), ("hann", 0.5), ("hann", 0.0),
                                                  ("hamming", 0.75)])
def test_welch_dof_matches_the_scatter_of_white_noise(window, overlap):
    """ν from Percival & Walden's formula against the estimate's own scatter: for white noise each
    bin is S·χ²_ν/ν, so var(P)/mean(P)² = 2/ν. 400 records × 60 interior bins; the empirical ν is
    good to about ±4 %."""
    rng = np.random.default_rng(7)
    x = rng.standard_normal((400, 4096))
    ratios = []
    for rec in x:
        p = welch_psd(rec, 1.0, segment_s=256, window=window, overlap=overlap, detrend=None)
        ratios.append(p.pxx[30:90])
    r = np.array(ratios)
    nu_empirical = 2.0 / (r.var(axis=0) / r.mean(axis=0) ** 2).mean()
    nu = p.dof
    if window == "boxcar" and overlap == 0.0:
        assert nu == pytest.approx(2 * 16)
    if window == "hann" and overlap == 0.5:
        assert nu == pytest.approx(2 * 31 / (1 + 2 * (1 - 1 / 31) * 0.1667**2), rel=2e-3)
    assert nu_empirical == pytest.approx(nu, rel=0.08)
    assert p.settings()["dof"] == nu


def test_peak_range_one_clear_peak_and_two_competing():
    fs, n = 10.0, 60_000
    t = np.arange(n) / fs
    rng = np.random.default_rng(3)
    noise = 0.3 * rng.standard_normal(n)
    one = np.sin(2 * np.pi * 0.5 * t) + noise
    p = welch_psd(one, fs, segment_s=102.4)
    pr = spectral.peak_range(p.f, p.pxx, p.dof)
    assert pr.regions == 1 and pr.f_lo <= 0.5 <= pr.f_hi and pr.f_hi - pr.f_lo <= 2 * p.df
    assert pr.f_peak == pytest.approx(0.5, abs=p.df / 4)
    # two tones of equal power: both are inside the range, as two regions
    two = np.sin(2 * np.pi * 0.5 * t) + np.sin(2 * np.pi * 1.3 * t) + noise
    p2 = welch_psd(two, fs, segment_s=102.4)
    pr2 = spectral.peak_range(p2.f, p2.pxx, p2.dof)
    assert pr2.regions == 2 and pr2.f_lo <= 0.5 + p2.df and pr2.f_hi >= 1.3 - p2.df
    # the weaker of two unequal tones (power ratio 1/4) is resolved away by a 50-window estimate
    p3 = welch_psd(np.sin(2 * np.pi * 0.5 * t) + 0.5 * np.sin(2 * np.pi * 1.3 * t) + noise, fs,
                   segment_s=102.4)
    assert spectral.peak_range(p3.f, p3.pxx, p3.dof).regions == 1
    # ...and a 2-window estimate cannot tell them apart (F(ν, ν) is wide at ν ≈ 4)
    short = welch_psd((np.sin(2 * np.pi * 0.5 * t) + 0.8 * np.sin(2 * np.pi * 1.3 * t))[:2048]
                      + noise[:2048], fs, segment_s=102.4, overlap=0.0)
    assert short.dof == pytest.approx(4.0)
    assert spectral.peak_range(short.f, short.pxx, short.dof).regions == 2
    with pytest.raises(SpectrumError, match="confidence"):
        spectral.peak_range(p.f, p.pxx, p.dof, confidence=1.0)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), dof=st.floats(2.0, 200.0), n=st.integers(8, 300),
       conf=st.floats(0.5, 0.98))
def test_peak_range_properties(seed, dof, n, conf):
    """The range always holds the highest bin and the interpolated peak, and a higher confidence
    never narrows it."""
    rng = np.random.default_rng(seed)
    f = np.arange(n) * 0.01
    p = rng.chisquare(dof, n) / dof * np.exp(-((f - rng.uniform(0, f[-1])) / 0.3) ** 2)
    pr = spectral.peak_range(f, p, dof, confidence=conf)
    k = 1 + int(np.argmax(p[1:]))
    assert pr.regions >= 1 and pr.f_lo <= f[k] <= pr.f_hi and pr.f_lo <= pr.f_peak <= pr.f_hi
    wider = spectral.peak_range(f, p, dof, confidence=min(0.999, conf + 0.01))
    assert wider.f_lo <= pr.f_lo and wider.f_hi >= pr.f_hi
