"""trialkit's PSD against buoys' own wave statistics (data nobody here wrote: shared/data/waves)."""

from __future__ import annotations

import datetime as dt
import math
import warnings

import numpy as np
import pytest

from trialkit import spectral, waves
from trialkit.errors import DataWarning

pytestmark = pytest.mark.realdata

WR = ("waves", "datawell_waverider_2005-07-01")
HIS_LAG_S = 180.0
"""The .his timestamp follows the end of the buoy's analysed window (8 × 256 samples = 1600 s) by
about 3 min: one lag for the whole day, where the record-to-record scatter is smallest (scanned from
−30 to +5 min in 20 s steps; at a lag of 0 the scatter is 2.3 % instead of 1.5 %)."""


def _day(shared) -> tuple[np.ndarray, dt.datetime, list]:
    """The day's 48 raw files placed on one 1.28 Hz time line (a few missing samples
    interpolated)."""
    folder = shared.file(*WR)
    files = sorted(folder.glob("*.raw"))
    assert len(files) == 48
    t0 = waves.raw_start_time(files[0])
    per = round(1800 * waves.WAVERIDER_FS)
    x = np.full(len(files) * per, np.nan)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        for f in files:
            _, h = waves.read_heave(f)
            i = round((waves.raw_start_time(f) - t0).total_seconds() * waves.WAVERIDER_FS)
            x[i : i + len(h)] = h[: len(x) - i]
    bad = np.isnan(x)
    assert bad.sum() < 50
    idx = np.arange(len(x))
    x[bad] = np.interp(idx[bad], idx[~bad], x[~bad])
    return x, t0, files


def test_read_heave_raw_units_and_bad_status(shared):
    f = shared.file(*WR, "buoy}2005-07-01T16h00Z.raw")  # holds the day's one bad-status sample
    with pytest.warns(DataWarning, match="1 heave samples flagged bad"):
        t, h = waves.read_heave(f)
    assert len(t) == len(h) > 2300
    assert np.allclose(np.diff(t), 1 / 1.28)
    assert np.all(np.isfinite(h))
    assert 0.3 < 4 * np.std(h) < 6.0  # metres, not cm


def test_waverider_hm0_tz_tp_against_his_every_record(shared):
    """The buoy's own window (8 × 256 samples, no taper, no overlap: ν = 16) against its .his row.

    Tp: within one 0.005 Hz bin of ours on most records, and on every record inside our Tp's 90 %
    range (bins whose density our estimate cannot tell from the peak's). The buoy computed its
    spectrum on board from data that is not bit-identical to the logged .raw (no alignment
    reproduces its Hm0 better than ~1.5 % record to record), so where a record has two near-equal
    peaks the two estimates may pick different ones. At ν = 16 that range is wide (median 0.045 Hz);
    the default estimate below (ν ≈ 30) narrows it."""
    x, t0, _ = _day(shared)
    his = waves.read_datawell_his(shared.file(*WR, "buoy}2005-07.his"))
    assert len(his) == 48
    fs = waves.WAVERIDER_FS
    n_bin = checked = 0
    hm0_ratios = []
    for _, row in his.iterrows():
        i1 = round(((row.time - t0).total_seconds() - HIS_LAG_S) * fs)
        i0 = i1 - 8 * 256
        if i0 < 0:
            continue  # the first record's window starts before this day's files
        p = spectral.welch_psd(x[i0:i1], fs, segment_s=256 / fs, window="boxcar", overlap=0.0)
        assert p.dof == pytest.approx(16.0)
        w = waves.wave_parameters(p.f, p.pxx, df=p.df, fmin=0.025, fmax=0.58, dof=p.dof)
        checked += 1
        hm0_ratios.append(w["hm0_m"] / row.hm0_m)
        assert w["hm0_m"] == pytest.approx(row.hm0_m, rel=0.05), row.time
        assert w["tz_s"] == pytest.approx(row.tz_s, rel=0.05), row.time
        # the buoy's Tp is quantised to its 0.005 Hz bins
        same_bin = abs(1 / w["tp_s"] - 1 / row.tp_s) <= p.df * 1.01
        n_bin += same_bin
        assert w["tp_min_s"] * 0.999 <= row.tp_s <= w["tp_max_s"] * 1.001, row.time
    assert checked == 47
    assert abs(np.mean(hm0_ratios) - 1) < 0.02
    assert np.std(hm0_ratios) < 0.02
    assert n_bin >= 38


def test_waverider_default_psd_per_file(shared):
    """The plain use: each 30-min file with trialkit's default Welch window (Hann, 50 %: ν ≈ 32)
    against its .his row; the buoy's Tp is inside our 90 % Tp range on every record."""
    his = waves.read_datawell_his(shared.file(*WR, "buoy}2005-07.his"))
    _, _, files = _day(shared)
    ratios, widths = [], []
    n_bin = 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DataWarning)
        for f in files:
            start = waves.raw_start_time(f)
            row = his[(his.time >= start) & (his.time < start + dt.timedelta(minutes=30))].iloc[0]
            _, h = waves.read_heave(f)
            par = waves.heave_parameters(h, waves.WAVERIDER_FS)
            assert par["nperseg"] == 256 and 25 < par["dof"] < 34
            ratios.append(par["hm0_m"] / row.hm0_m)
            assert par["tp_min_s"] * 0.999 <= row.tp_s <= par["tp_max_s"] * 1.001, f.name
            same_bin = abs(1 / par["tp_s"] - 1 / row.tp_s) <= par["df_hz"] * 1.01
            n_bin += same_bin
            widths.append(1 / par["tp_min_s"] - 1 / par["tp_max_s"])
    r = np.array(ratios)
    assert abs(r.mean() - 1) < 0.02 and r.std() < 0.05 and np.all(np.abs(r - 1) < 0.12)
    assert n_bin >= 36
    assert np.median(widths) <= 4 * 0.005 + 1e-9  # a few bins, not the whole swell band


def test_ndbc_41010_hm0_vs_wvht(shared):
    spectra = waves.read_ndbc_spectra(shared.file("waves", "ndbc", "41010.data_spec"))
    summ = waves.read_ndbc_summary(shared.file("waves", "ndbc", "41010.spec"))
    assert len(spectra) == len(summ) == 149
    assert len(spectra[0].f) == 46
    for s in spectra:
        dt_s = (summ.time - s.time).abs()
        i = dt_s.idxmin()
        assert dt_s[i] <= dt.timedelta(minutes=10)  # summary rows are stamped 10 min earlier
        hm0 = waves.wave_parameters(s.f, s.s, df=s.df)["hm0_m"]
        # WVHT is printed to 0.1 m: allow that rounding plus 5 %
        assert abs(hm0 - summ.WVHT[i]) <= 0.05 + 0.05 * summ.WVHT[i], s.time


def test_ndbc_historical_gz(shared):
    spectra = waves.read_ndbc_spectra(shared.file("waves", "ndbc", "46042w1996.txt.gz"))
    assert len(spectra) == 8712 and len(spectra[0].f) == 38
    hm0 = np.array([waves.wave_parameters(s.f, s.s, df=s.df)["hm0_m"] for s in spectra])
    assert np.nanmedian(hm0) == pytest.approx(2.02, abs=0.03)
    assert np.nanmax(hm0) == pytest.approx(6.47, abs=0.03)


def test_spotter_hs_tm01_tp(shared):
    recs = waves.read_spotter_csv(shared.file("waves", "spotter", "spotter_20210929b.csv"))
    assert len(recs) == 21
    for r in recs:
        w = waves.wave_parameters(r.f, r.s, df=r.df)
        assert w["hm0_m"] == pytest.approx(r.reported["hm0_m"], rel=0.005)
        assert w["tm01_s"] == pytest.approx(r.reported["tm01_s"], rel=0.005)


def test_datawell_spt(shared):
    files = sorted(shared.file("waves", "datawell_spt").glob("*.spt"))
    assert len(files) == 2
    for f in files:
        s = waves.read_datawell_spt(f)
        assert len(s.f) == 64
        w = waves.wave_parameters(s.f, s.s, df=s.df)
        assert w["hm0_m"] == pytest.approx(s.reported["hm0_m"], rel=0.01)
        assert w["tz_s"] == pytest.approx(s.reported["tz_s"], rel=0.01)


def test_read_heave_csv(tmp_path):
    p = tmp_path / "h.csv"
    t = np.arange(0, 600, 0.5)
    z = 0.5 * np.sin(2 * np.pi * 0.1 * t)
    with open(p, "w") as f:
        f.write("time [s],heave [cm]\n")
        for a, b in zip(t, z * 100, strict=True):
            f.write(f"{a},{b}\n")
    _tt, h = waves.read_heave(p)
    np.testing.assert_allclose(h, z, atol=1e-9)
    par = waves.heave_parameters(h, 2.0, fmin=0.0, fmax=1.0)
    assert par["hm0_m"] == pytest.approx(4 * 0.5 / math.sqrt(2), rel=0.02)
    assert par["tp_s"] == pytest.approx(10.0, rel=0.01)
    bad = tmp_path / "bad.csv"
    bad.write_text("a,b\n1,2\n")
    from trialkit.errors import InputError

    with pytest.raises(InputError, match="time column"):
        waves.read_heave(bad)
