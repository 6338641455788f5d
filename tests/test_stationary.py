"""The stationarity rule of `segments --auto` (trialkit.stationary): changes found, not only given.

Synthetic series are AR(1) noise x_t = φ x_{t−1} + e_t at 20 Hz with correlation time τ [s]
(φ = exp(−1/(τ·20 Hz))), unit variance. The rates measured on larger samples are in the module
docstring of trialkit.stationary; here, smaller samples that would fail if those rates were wrong.
"""

from __future__ import annotations

import itertools
import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
import scipy.signal
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from trialkit.cli import main
from trialkit.errors import InputError
from trialkit.stationary import find_common_stationary, find_stationary
from trialkit.store import TrialWriter

FS = 20.0
SAMPLE = Path(__file__).resolve().parents[1] / "datasets" / "sample"


def ar1(n: int, tau_s: float, rng: np.random.Generator, fs: float = FS) -> np.ndarray:
    """Stationary AR(1) noise of unit variance and correlation time ``tau_s`` [s]."""
    phi = math.exp(-1.0 / (tau_s * fs))
    e = rng.standard_normal(n) * math.sqrt(1.0 - phi * phi)
    return scipy.signal.lfilter([1.0], [1.0, -phi], e, zi=[rng.standard_normal()])[0]


def one_stretch(info: dict) -> bool:
    c = info["candidates"]
    return len(c) == 1 and c[0]["accepted"] and c[0]["change"] is None


# ---------------------------------------------------------------------------------------------------
# detection and false alarms
def test_variance_doubling_ends_a_stretch_at_its_edge():
    """2× variance after 600 s of 1200 s (AR(1), τ = 0.5 s): every record ends a stretch there."""
    rng = np.random.default_rng(1)
    t = np.arange(0, 1200, 1 / FS)
    for _ in range(8):
        x = ar1(len(t), 0.5, rng)
        x[t >= 600] *= math.sqrt(2.0)
        segs, info = find_stationary(t, x, None)
        ends = [c for c in info["candidates"] if c["change"]]
        assert len(ends) == 1 and abs(ends[0]["t1"] - 600) <= 60, info["candidates"]
        ch = ends[0]["change"]
        assert ends[0]["ended_by"] == "variance change" and ch["variance_ratio"] == pytest.approx(2, rel=0.2)
        assert ch["lr"] >= info["rule"]["threshold"] and "×" in ch["detail"]
        assert [s.name for s in segs] == ["A1", "A2"]


def test_small_variance_change_does_not_end_a_stretch():
    """1.2× (below the default tolerance of 1.5×): one stretch, even where the record resolves it."""
    rng = np.random.default_rng(2)
    t = np.arange(0, 1200, 1 / FS)
    for _ in range(8):
        x = ar1(len(t), 0.5, rng)
        x[t >= 600] *= math.sqrt(1.2)
        _, info = find_stationary(t, x, None)
        assert one_stretch(info), info["candidates"]
    # two hours resolve 1.2× (about 5.5 standard deviations): the tolerance is what holds it, and
    # with var_tol 1.1 the same change ends the stretch
    t = np.arange(0, 7200, 1 / FS)
    x = ar1(len(t), 0.5, rng)
    x[t >= 3600] *= math.sqrt(1.2)
    _, info = find_stationary(t, x, None)
    assert one_stretch(info)
    _, info = find_stationary(t, x, None, var_tol=1.1)
    assert any(c["change"] and abs(c["t1"] - 3600) <= 600 for c in info["candidates"])


def test_mean_shift_ends_a_stretch():
    rng = np.random.default_rng(3)
    t = np.arange(0, 1200, 1 / FS)
    for _ in range(5):
        x = ar1(len(t), 0.5, rng)
        x[t >= 600] += 1.0
        _, info = find_stationary(t, x, None, unit="m")
        ends = [c for c in info["candidates"] if c["change"]]
        assert len(ends) == 1 and abs(ends[0]["t1"] - 600) <= 60
        assert ends[0]["ended_by"] == "mean shift"
        assert ends[0]["change"]["mean_shift"] == pytest.approx(1, abs=0.15)
        assert " m " in ends[0]["change"]["detail"]  # in the channel's unit


def test_false_alarm_rate_on_stationary_ar1():
    """Stationary AR(1) records are one accepted stretch; the module states ≤ 1 % (τ = 0.5 s: 0 of
    400, τ = 5 s: 3 of 400 at 1800 s). Here 60 records: a rate of 10 % would show as ≥ 3 with
    probability 0.95."""
    rng = np.random.default_rng(4)
    t = np.arange(0, 1800, 1 / FS)
    bad = 0
    for k in range(60):
        x = ar1(len(t), 0.5 if k % 2 else 5.0, rng)
        _, info = find_stationary(t, x, None)
        bad += not one_stretch(info)
    assert bad <= 2


def test_threshold_comes_from_the_record_and_the_false_alarm_rate():
    rng = np.random.default_rng(5)
    t = np.arange(0, 1800, 1 / FS)
    x = ar1(len(t), 0.5, rng)
    _, a = find_stationary(t, x, 1)
    _, b = find_stationary(t, x, 1, false_alarm=0.2)
    _, c = find_stationary(t, x, 1)
    assert b["rule"]["threshold"] < a["rule"]["threshold"] == c["rule"]["threshold"]  # seeded
    assert a["rule"]["false_alarm"] == 0.01 and a["rule"]["simulations"] == 999
    p = a["per_channel"]["x"]
    # AR(1) with τ = 0.5 s in 60 s blocks: ν ≈ 2·60/(1 s) ≈ 120 degrees of freedom per block
    assert 80 < p["block_variance_dof_median"] < 200 and p["overdispersion_variance"] < 2


def test_needs_every_channel_and_names_the_channel():
    rng = np.random.default_rng(6)
    t = np.arange(0, 2400, 1 / FS)
    a, b = ar1(len(t), 0.5, rng), ar1(len(t), 0.5, rng)
    b[t >= 1200] *= 2.0  # 4× variance in b only
    segs, info = find_common_stationary([("s:a", t, a), ("s:b", t, b)], 3, {},
                                        units={"s:a": "rad", "s:b": "rad"})
    assert [round(s.t1 / 60) for s in segs][:1] == [20]
    ends = [c for c in info["candidates"] if c["change"]]
    assert ends[0]["ended_by"] == "variance change in s:b" and "°²" in ends[0]["change"]["detail"]
    assert info["channel"] == "s:a ∩ s:b" and set(info["per_channel"]) == {"s:a", "s:b"}
    assert info["requested"] == 3 and "only 2 of 3" in info["note"]


def test_gaps_bridged_or_ending_and_trends_in_units():
    """A 5 s dropout is bridged (a quarter block is allowed), a 60 s one ends a stretch. A ramp of
    3 σ is cut where its mean has moved by the tolerance ("mean shift", in degrees); with mean
    shifts tolerated up to 5 σ the same ramp is rejected for its trend, reported in degrees and
    stored in SI."""
    rng = np.random.default_rng(7)
    t = np.arange(0, 3600, 1 / FS)
    x = np.deg2rad(0.1) * ar1(len(t), 0.5, rng)
    keep = ~(((t > 700) & (t < 705)) | ((t > 1800) & (t < 1860)))
    ramp = (t > 1860)
    x[ramp] += np.deg2rad(0.3) * (t[ramp] - 1860) / 1740  # 3 σ over the last stretch
    _, info = find_stationary(t[keep], x[keep], None, unit="rad")
    c = info["candidates"]
    assert c[0]["ended_by"] == "gap" and c[0]["bridged_gaps"] == 1
    assert c[0]["accepted"] and c[0]["t1"] == pytest.approx(1800, abs=0.1)
    assert len(c) >= 3 and all(x["ended_by"] == "mean shift" for x in c[1:-1])
    assert all(" °" in x["change"]["detail"] for x in c[1:-1])
    _, info = find_stationary(t[keep], x[keep], None, unit="rad", mean_tol=5)
    c = info["candidates"]
    assert len(c) == 2 and not c[1]["accepted"]
    assert c[1]["reason"].startswith("trend: the mean drifts by +0.") and "°" in c[1]["reason"]
    assert c[1]["trend"]["unit"] == "rad"
    assert c[1]["trend"]["mean_drift"] == pytest.approx(np.deg2rad(0.3), rel=0.3)


def test_empty_and_bad_inputs_say_why():
    _, info = find_stationary([0.0], [1.0], 2)
    assert info["candidates"] == [] and info["note"].startswith("no candidates: fewer than two")
    t = np.arange(0, 100, 1.0)
    _, info = find_common_stationary([("a", t, t), ("b", t + 200, t)], 1, {})
    assert info["note"].startswith("no candidates: the channels share no time")
    for bad, name in [({"false_alarm": 1.5}, "false_alarm"), ({"block_s": -1}, "block_s"),
                      ({"bogus": 1}, "bogus")]:
        with pytest.raises(InputError) as e:
            find_common_stationary([("a", t, t)], 1, bad)
        assert e.value.parameter == name
    _, info = find_stationary(t, np.sin(t), None)
    assert info["requested"] is None


def test_wrapping_angle_is_unwrapped():
    """A heading oscillating about ±180°: one stationary stretch with its mean near 180°."""
    rng = np.random.default_rng(8)
    t = np.arange(0, 1800, 1 / FS)
    x = np.angle(np.exp(1j * (math.pi + 0.05 * ar1(len(t), 0.5, rng))))
    _, info = find_stationary(t, x, None, unit="rad")
    assert one_stretch(info) and info["per_channel"]["x"]["unwrapped"]
    m = info["candidates"][0]["channels"]["x"]["mean"]
    assert abs(math.remainder(m - math.pi, 2 * math.pi)) < 0.01


# ---------------------------------------------------------------------------------------------------
# properties
@settings(max_examples=30, deadline=None)
@given(duration=st.floats(60, 3000), fs=st.sampled_from([1.0, 4.0, 10.0]),
       steps=st.lists(st.tuples(st.floats(0, 1), st.floats(0.3, 3.0), st.floats(-2, 2)), max_size=3),
       gaps=st.lists(st.tuples(st.floats(0, 1), st.floats(0.5, 120)), max_size=3),
       nans=st.integers(0, 50), seed=st.integers(0, 2**31), n=st.one_of(st.none(), st.integers(1, 4)))
def test_find_stationary_properties(duration, fs, steps, gaps, nans, seed, n):
    """Stretches lie within the record, in time order, apart, each at least min_duration_s."""
    rng = np.random.default_rng(seed)
    t = np.arange(0, duration, 1 / fs)
    x = ar1(len(t), 2.0, rng, fs)
    for where, factor, shift in steps:
        x[t >= where * duration] = x[t >= where * duration] * factor + shift
    keep = np.ones(len(t), dtype=bool)
    for where, length in gaps:
        keep &= ~((t > where * duration) & (t < where * duration + length))
    x[rng.integers(0, len(t), nans)] = np.nan
    t, x = t[keep], x[keep]
    segs, info = find_stationary(t, x, n)
    ok = np.isfinite(x)
    lo, hi = (float(t[ok][0]), float(t[ok][-1])) if ok.sum() > 1 else (math.nan, math.nan)
    min_d = info["rule"]["min_duration_s"]
    assert n is None or len(segs) <= n
    for s in segs:
        assert lo <= s.t0 < s.t1 <= hi and s.duration >= min_d - 1e-9
    assert all(a.t1 < b.t0 for a, b in itertools.pairwise(segs))
    cands = info["candidates"]
    assert all(a["t1"] <= b["t0"] for a, b in itertools.pairwise(cands))
    assert sum(c["accepted"] for c in cands) == len(segs) == info["found"]
    assert all(c["reason"] for c in cands)
    if not segs:
        assert info.get("note")


# ---------------------------------------------------------------------------------------------------
# real records
def _designed_edges() -> list[float]:
    import pandas as pd

    truth = pd.read_parquet(SAMPLE / "truth.parquet")
    s = truth["stretch"].to_numpy()
    tt = truth["t"].to_numpy()
    cut = np.flatnonzero(s[1:] != s[:-1]) + 1
    return [float(tt[0]), *(float(tt[i]) for i in cut), float(tt[-1])]


@pytest.fixture(scope="module")
def sample_trial(tmp_path_factory):
    if not (SAMPLE / "towed_body.mcap").exists() or not (SAMPLE / "truth.parquet").exists():
        pytest.skip("bundled sample trial not present")
    from trialkit.attitude.trial import attitude_from_trial
    from trialkit.ingest import ingest

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = ingest([str(SAMPLE / "towed_body.mcap")], str(tmp_path_factory.mktemp("s") / "t"))
        attitude_from_trial(tr, "towed_body/towed/imu", smooth=True)
    return tr.path


def test_highpass_sees_a_wave_band_change_under_a_slow_mode():
    """A towed body's pitch: a slow mode (0.01–0.03 Hz, std 3) that the sea hardly sets, and a
    wave-band response (0.1–0.25 Hz) whose variance doubles at 600 s. The whole record's variance
    changes by ×1.05 and ends nothing; judged above 0.05 Hz, the change ends a stretch at 600 s."""
    t = np.arange(0, 1200, 1 / FS)
    band = scipy.signal.butter(4, [0.1, 0.25], btype="bandpass", fs=FS, output="sos")
    slow = scipy.signal.butter(2, [0.01, 0.03], btype="bandpass", fs=FS, output="sos")
    raw_found = hp_found = 0
    for seed in range(6):
        rng = np.random.default_rng(seed)
        wave = scipy.signal.sosfilt(band, rng.standard_normal(len(t)))
        wave *= math.sqrt(0.5) / wave.std()
        wave[t >= 600] *= math.sqrt(2.0)
        mode = scipy.signal.sosfilt(slow, rng.standard_normal(len(t)))
        x = 3.0 * mode / mode.std() + wave
        for opts, count in (({}, "raw"), ({"highpass_hz": 0.05}, "hp")):
            _, info = find_stationary(t, x, None, **opts)
            ends = [c for c in info["candidates"] if c["change"]]
            hit = len(ends) == 1 and abs(ends[0]["t1"] - 600) <= 60
            if count == "raw":
                raw_found += hit
            else:
                hp_found += hit
                assert info["rule"]["highpass_hz"] == 0.05
    assert raw_found == 0 and hp_found >= 5


def test_highpass_above_nyquist_is_one_clear_line(tmp_path):
    t = np.arange(0, 700, 1 / FS)
    with pytest.raises(InputError, match=r"highpass_hz 15\.0.*Nyquist"):
        find_stationary(t, np.sin(t), None, highpass_hz=15.0)


def test_bundled_sample_wave_band_stretches(sample_trial):
    """Judged above 0.05 Hz (the sea's wave band), the sample's pitch and roll give three
    stretches; the second and third designed edges come back within one block. The first comes
    back two blocks late, at 720 s: the sea of stretch II starts with a lull (the glider's own
    wave-band heave-acceleration variance 0.075 (m/s²)² in 600–660 s, against 0.08–0.12 in
    stretch I and 0.12–0.21 in the rest of stretch II), so the towed body's wave-band pitch in
    600–720 s is stretch I's (0.48 and 0.60 °² per minute, against 0.26–0.62 °² in stretch I and a
    mean of 1.08 °² in the rest of stretch II)."""
    edges = _designed_edges()
    r = CliRunner().invoke(main, ["segments", str(sample_trial), "--auto", "3", "--auto-set",
                                  "highpass_hz=0.05", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    auto = [s for s in d["segments"] if s["source"] == "auto"]
    assert len(auto) == 3, d["auto"]["candidates"]
    assert abs(auto[0]["t0"] - edges[0]) <= 60 and abs(auto[0]["t1"] - edges[1]) <= 180
    assert abs(auto[1]["t1"] - edges[2]) <= 60 and abs(auto[2]["t0"] - edges[2]) <= 60
    assert abs(auto[2]["t1"] - edges[3]) <= 60
    r = CliRunner().invoke(main, ["segments", str(sample_trial), "--auto", "3", "--auto-set",
                                  "highpass_hz=0.05"])
    assert r.exit_code == 0 and "above 0.05 Hz" in r.output


@pytest.mark.xfail(strict=True, reason="the sample regenerated from the whole system (issue 16: glider mode, "
                   "JONSWAP seas) hides its first change (Hs 0.7 -> 1.3 m, Tp 6 -> 7.5 s at 600 s) from the "
                   "rule: 2 of 3 stretches come back (60-1260 s, 1260-1800 s). Pitch variance, dominated by "
                   "the body's ~0.02 Hz mode (nu ~ 3 per 60 s block), moves only x1.14 across 600 s; the "
                   "change is in the 0.067-0.133 Hz octave (x4.5, about 11 in likelihood ratio against "
                   "a threshold of 17-21) and in a depth mean step of -1.75 kPa; benchmarks/RESULTS.md "
                   "'Stretches found on the sample (issue 13 item 7)'. Judged above 0.05 Hz (the wave "
                   "band) the change is found, but at 720 s: stretch II's sea starts with a lull "
                   "(the glider's own heave-acceleration variance in 600-660 s is below stretch I's); "
                   "test_bundled_sample_wave_band_stretches; issue 13 item 7 stays open")
def test_bundled_sample_stretches_come_back(sample_trial):
    """The sample's three designed stretches (sea state and tow speed change every 600 s) come
    back within one block (60 s) of their edges when the towed body's depth is among the channels
    (the tow speed sets it); with pitch and roll alone, every edge found is a designed one."""
    edges = _designed_edges()
    assert len(edges) == 4
    depth = "towed_body/towed/depth:fluid_pressure"
    r = CliRunner().invoke(main, ["segments", str(sample_trial), "--auto", "3", "--auto-channels",
                                  f"attitude:pitch,attitude:roll,{depth}", "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    auto = [s for s in d["segments"] if s["source"] == "auto"]
    assert len(auto) == 3 and d["auto"]["requested"] == 3
    for k, s in enumerate(auto):
        assert abs(s["t0"] - edges[k]) <= 60 and abs(s["t1"] - edges[k + 1]) <= 60, (k, s["t0"], s["t1"])
    r = CliRunner().invoke(main, ["segments", str(sample_trial), "--auto", "3", "--json"])
    d = json.loads(r.stdout)
    found = [c["t1"] for c in d["auto"]["candidates"] if c["change"]]
    assert found and all(min(abs(e - f) for e in edges[1:-1]) <= 60 for f in found)
    r = CliRunner().invoke(main, ["segments", str(sample_trial), "--auto", "3"])
    assert r.exit_code == 0 and "ended by variance change in attitude:pitch: variance ×" in r.output
    assert "°²" in r.output


def test_ardusub_dive(shared, tmp_path):
    """A real dive: level at −1.8° for 282 s, then pitched down to −39°: one stationary stretch,
    the pitch-down split off and every candidate listed with its reason."""
    from trialkit.ingest import ingest

    log = shared.file("mavlink", "ardusub_dive_2023-04-18_11-03-34.tlog")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        tr = ingest([str(log)], str(tmp_path / "t"))
    r = CliRunner().invoke(main, ["segments", str(tr.path), "--channels", "ATTITUDE:pitch",
                                  "--auto", "3"])
    assert r.exit_code == 0, r.output
    lines = r.output.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("--auto 3:"))
    cands = [ln for ln in lines[i + 1:] if ln.startswith(("  +", "  -"))]
    assert len(cands) >= 2 and sum(ln.startswith("  +") for ln in cands) == 1
    assert "only 1 of 3" in lines[-1]
    r = CliRunner().invoke(main, ["segments", str(tr.path), "--channels", "ATTITUDE:pitch",
                                  "--auto", "3", "--json"])
    d = json.loads(r.stdout)
    a1 = next(s for s in d["segments"] if s["name"] == "A1")
    assert a1["t1"] == pytest.approx(282, abs=16) and a1["channels"]["ATTITUDE:pitch"]["unit"] == "rad"


def test_cli_auto_settings_speak_flags(tmp_path):
    t = np.arange(0, 1200, 1 / FS)
    x = ar1(len(t), 0.5, np.random.default_rng(9))
    with TrialWriter(tmp_path / "t") as w:
        w.write_stream("attitude", {"t": t + 1.7e9, "roll": 0.01 * x, "pitch": 0.01 * x},
                       {"roll": "rad", "pitch": "rad"}, time_base="utc", derived=True)
    r = CliRunner().invoke(main, ["segments", str(tmp_path / "t"), "--auto", "1", "--auto-set",
                                  "false_alarm=2"])
    assert r.exit_code == 1 and r.stderr.strip().startswith("trialkit: --auto-set false_alarm 2.0")
    r = CliRunner().invoke(main, ["segments", str(tmp_path / "t"), "--auto", "2", "--json"])
    d = json.loads(r.stdout)
    assert d["auto"]["requested"] == 2 and d["auto"]["found"] == 1
    assert all(isinstance(c["t0"], float) for c in d["auto"]["candidates"])
