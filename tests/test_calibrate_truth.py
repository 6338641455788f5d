"""Calibration that tells the truth (issue 13): rows in their own SEs, identifiability and held
parameters, intervals, joint segments with shared systematic errors, the validation verdict, the
slow channels (depth from pressure, lead fish, tension), the output, and bad input.

The fast tests use the stand-in oscillator of ``test_calibrate.py``; the slow ones the bundled
simulator: the two cases of the issue (a RUN with normal drag 1.45 and wave-section bending
stiffness 0.4; the bundled sample as ``trialkit demo`` calibrates it) and a small coverage check.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from trialkit.cli import main
from trialkit.errors import ConfigError, InputError
from trialkit.simulator import calibrate as cal
from trialkit.simulator.calibrate import residuals as rs
from trialkit.store import TrialWriter, open_trial

sys.path.insert(0, str(Path(__file__).parent))
from test_calibrate import TRUE, Oscillator, _trial, _waves

ALIGN = cal.NoiseOptions(sigma_alignment=math.radians(0.1))


# -------------------------------------------------------------------------------------------------
# rows, their SEs, whitening
# -------------------------------------------------------------------------------------------------
def test_whitening_counts_a_shared_systematic_error_once() -> None:
    """Two segments' mean-pitch rows sharing one alignment error: the whitened χ² is the profile
    over that one nuisance (a Gaussian prior of its σ), not two independent errors."""
    rnd, sysd = 0.02, 0.25
    a = rs.TargetRows("pitch_mean", np.array([0.3]), np.array([rnd]), {"alignment": np.array([sysd])})
    b = rs.TargetRows("pitch_mean", np.array([0.3]), np.array([rnd]), {"alignment": np.array([sysd])})
    white, se = rs.whiten([a, b])
    assert se == pytest.approx([math.hypot(rnd, sysd)] * 2)
    # profile over one shared offset δ ~ N(0, σ²): min_δ Σ((v − δ)/r)² + (δ/σ)²
    v = np.array([0.3, 0.3])
    delta = np.sum(v / rnd**2) / (2 / rnd**2 + 1 / sysd**2)
    chi2 = float(np.sum(((v - delta) / rnd) ** 2) + (delta / sysd) ** 2)
    assert float(white @ white) == pytest.approx(chi2, rel=1e-9)
    # counted per segment, the one alignment error would be charged twice ...
    assert float(white @ white) == pytest.approx(0.5 * float(np.sum((v / se) ** 2)), rel=0.01)
    # ... and it would excuse offsets of opposite sign, which one shared error cannot explain
    c = rs.TargetRows("pitch_mean", np.array([-0.3]), np.array([rnd]), {"alignment": np.array([sysd])})
    w2, _ = rs.whiten([a, c])
    assert float(w2 @ w2) == pytest.approx(2 * (0.3 / rnd) ** 2, rel=1e-6)
    assert float(w2 @ w2) > 100 * float(np.sum((v / se) ** 2))
    # one segment: division by the total SE
    (w1,), _ = rs.whiten([a])
    assert w1 == pytest.approx(0.3 / math.hypot(rnd, sysd))


def test_psd_rows_whitened_with_the_bin_correlation() -> None:
    corr = np.array([1.0, 0.46, 0.037])
    groups = rs.psd_groups(np.array([True, True, True, False, True]), 1)
    assert [g.tolist() for g in groups] == [[0], [1], [2], [4]]
    c = rs.group_correlation(groups, corr)
    assert c[0, 1] == pytest.approx(0.46) and c[0, 2] == pytest.approx(0.037)
    assert c[2, 3] == pytest.approx(0.037) and c[0, 3] == 0.0
    # a smooth offset common to neighbouring correlated bins carries less than independent bins
    rows = rs.TargetRows("pitch_psd", np.ones(4), np.full(4, 0.5), corr=c)
    white, _ = rs.whiten([rows])
    assert float(white @ white) < 4 / 0.25
    # band means: the correlation of group means from R
    g4 = rs.psd_groups(np.ones(8, dtype=bool), 4)
    assert [len(g) for g in g4] == [4, 4]
    assert 0 < rs.group_correlation(g4, corr)[0, 1] < 0.2


def test_redundant_targets_only_without_the_pitch_psd() -> None:
    w = rs.effective_weights(rs.DEFAULT_WEIGHTS)
    assert w["pitch_variance"] == 0 and w["dominant_frequency"] == 0 and w["pitch_psd"] == 1
    w = rs.effective_weights({**rs.DEFAULT_WEIGHTS, "pitch_psd": 0})
    assert w["pitch_variance"] == 1 and w["dominant_frequency"] == 1


# -------------------------------------------------------------------------------------------------
# the fit, its output and its verdicts (oscillator)
# -------------------------------------------------------------------------------------------------
def test_result_says_intervals_methods_chi2_and_verdict(tmp_path: Path, capsys) -> None:
    trial = open_trial(_trial(tmp_path / "trial"))
    names = ["osc.omega", "osc.zeta", "osc.accel_gain"]
    start = {**TRUE, "osc.omega": 1.1, "osc.zeta": 0.3, "osc.accel_gain": 0.025}
    res = cal.calibrate(trial, "40:160", model=Oscillator(start), params=names,
                        bounds={"osc.omega": (0.3, 5.0), "osc.zeta": (0.02, 2.0),
                                "osc.accel_gain": (1e-3, 1.0)},
                        workers=1, validate=["20:100"], noise=ALIGN)
    d = json.loads(json.dumps(res.to_dict()))
    for p in d["parameters"]:
        assert p["method"] in ("profile", "surrogate", "Wald")
        assert p["verdict"] in ("identified", "constrained")
        assert p["interval"].startswith("[") and p["ci95"][0] <= TRUE[p["name"]] <= p["ci95"][1]
    chi = d["chi2"]
    assert chi["dof"] == chi["rows"] - len(d["parameters"])
    assert set(chi["per_target"]) >= {"pitch_psd", "accel_psd", "pitch_mean"}
    assert chi["total"] == pytest.approx(sum(v["chi2"] for v in chi["per_target"].values()))
    # the identifiability was analysed before the fit, in 2n + 1 runs
    assert d["identifiability"]["runs"] == 2 * len(names) + 1
    assert {p["name"] for p in d["identifiability"]["parameters"]} == set(names)
    v = d["validation_verdict"]
    assert v["validated"] is True and v["text"].startswith("validated")
    assert d["validation"][0]["rows_total"] > 0
    from trialkit.cli.calibrate import _print_result

    _print_result(res)
    out = capsys.readouterr().out
    assert "identifiability at the start" in out and "validation: validated" in out
    assert "χ² per target" in out and "for ν =" in out
    for p in res.parameters:
        assert f"{p.name}" in out and p.interval in out and p.method in out


def test_a_model_error_is_not_validated_and_says_where(tmp_path: Path) -> None:
    """Fitted where the towed body follows the oscillator, judged where it does not (the
    held-out stretch has another gain): "not validated", naming the target and by how much."""
    t = np.arange(0, 320, 0.05)
    _, acc = _waves(t)
    other = {**TRUE, "osc.gain": 0.008}
    th_a, _ = Oscillator(TRUE).respond(TRUE, t, acc)
    th_b, _ = Oscillator(other).respond(other, t, acc)
    th = np.where(t < 170, th_a, th_b)
    rng = np.random.default_rng(2)
    th = th + rng.normal(0, math.radians(0.05), len(t))
    path = _trial(tmp_path / "base", 320.0)
    src = open_trial(path)
    with TrialWriter(tmp_path / "trial") as w:
        sink = w.source("sim", None, "towsim")
        for name in ("tow_point", "imu", "towed_body"):
            df = src.stream(f"sim/{name}")
            cols = {c: df[c].to_numpy() for c in df.columns}
            if name == "towed_body":
                cols["pitch"] = th
            sink.append(name, cols, src.units(f"sim/{name}"))
    trial = open_trial(tmp_path / "trial")
    res = cal.calibrate(trial, "30:160", model=Oscillator(TRUE), params=["osc.zeta"],
                        bounds={"osc.zeta": (0.02, 2.0)}, workers=1, validate=["190:310"],
                        noise=ALIGN, scan=0)
    v = res.verdict
    assert v is not None and v.validated is False
    assert v.text.startswith("not validated: 190:310 s pitch_psd off by")
    assert "dB" in v.text and "quantile of χ²" in v.text


def test_joint_segments_one_parameter_set(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 260.0))
    start = {**TRUE, "osc.omega": 1.1, "osc.zeta": 0.3}
    kw = dict(model=Oscillator(start), params=["osc.omega", "osc.zeta"],
              bounds={"osc.omega": (0.3, 5.0), "osc.zeta": (0.02, 2.0)}, workers=1, noise=ALIGN,
              scan=0)
    one = cal.calibrate(trial, "30:130", **kw)
    both = cal.calibrate(trial, ["30:130", "140:240"], **kw)
    assert [f.label for f in both.fits] == ["30:130", "140:240"]
    assert both.chi2 is not None and one.chi2 is not None
    assert both.chi2.rows > one.chi2.rows
    # one mean-pitch row per segment, their shared alignment error counted once (whitened)
    assert both.chi2.per_target["pitch_mean"][1] == 2
    for p in both.parameters:
        assert p.ci95[0] <= TRUE[p.name] <= p.ci95[1], p
        q = next(x for x in one.parameters if x.name == p.name)
        assert (p.ci95[1] - p.ci95[0]) < (q.ci95[1] - q.ci95[0]) * 1.05


def test_free_anyway_keeps_a_parameter_the_data_cannot_see(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 160.0))
    kw = dict(model=Oscillator(TRUE), params=["osc.mean", "osc.accel_gain"],
              bounds={"osc.mean": (-0.2, 0.2), "osc.accel_gain": (1e-3, 1.0)},
              weights="accel_psd=0", workers=1, noise=ALIGN, scan=0, interval_evals=40)
    res = cal.calibrate(trial, "30:150", free_anyway=["osc.accel_gain"], **kw)
    assert not res.held
    p = next(p for p in res.parameters if p.name == "osc.accel_gain")
    assert not p.identifiable and p.verdict == "not identified"
    assert "unbounded" in p.interval or "≥" in p.interval or "≤" in p.interval
    assert "free_anyway" in p.reason
    with pytest.raises(ConfigError, match="free_anyway"):
        cal.calibrate(trial, "30:150", free_anyway=["osc.nothing"], **kw)


def test_identify_only_spends_2n_plus_1_runs_and_fits_nothing(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 160.0))
    res = cal.identify_parameters(trial, "30:150", model=Oscillator(TRUE),
                                  params=["osc.omega", "osc.accel_gain"],
                                  bounds={"osc.omega": (0.3, 5.0), "osc.accel_gain": (1e-3, 1.0)},
                                  weights="accel_psd=0", workers=1)
    assert res.identify_only and res.evaluations == 5 and not res.parameters
    assert [h.name for h in res.held] == ["osc.accel_gain"]
    assert res.identifiability["free"] == ["osc.omega"]
    with pytest.raises(cal.CalibrationError, match="writes nothing"):
        res.write(tmp_path / "f.toml")


# -------------------------------------------------------------------------------------------------
# slow channels and bad input
# -------------------------------------------------------------------------------------------------
def _with_channel(tmp_path: Path, cols: dict[str, np.ndarray], units: dict[str, str]) -> Path:
    path = _trial(tmp_path / "base", 120.0)
    src = open_trial(path)
    with TrialWriter(tmp_path / "trial") as w:
        sink = w.source("sim", None, "towsim")
        for name in ("tow_point", "imu", "towed_body"):
            df = src.stream(f"sim/{name}")
            sink.append(name, {c: df[c].to_numpy() for c in df.columns}, src.units(f"sim/{name}"))
        w.source("depth", None, "csv").append("", cols, units)
    return tmp_path / "trial"


def test_depth_from_pressure_with_stated_density_and_atmosphere(tmp_path: Path) -> None:
    t = np.arange(0, 120, 0.5)
    p = 101325.0 + 1025.0 * 9.80665 * 30.0 + np.zeros_like(t)
    trial = open_trial(_with_channel(tmp_path, {"t": t, "p": p / 100.0}, {"p": "hPa"}))
    bo = cal.body_record(trial, body_depth="depth:p")
    assert bo.depth is not None and bo.depth.kind == "pressure"
    gl = cal.glider_record(trial)
    seg = cal.segment_data("20:100", gl, bo, 20.0, 100.0, 0.0)
    assert seg.measured.depth_mean == pytest.approx(30.0, abs=1e-6)
    opts = cal.NoiseOptions(water_density=1020.0)
    seg2 = cal.segment_data("20:100", gl, bo, 20.0, 100.0, 0.0, options=opts)
    assert seg2.measured.depth_mean == pytest.approx(30.0 * 1025.0 / 1020.0, rel=1e-9)


@pytest.mark.parametrize(("cols", "units", "message"), [
    ({"d": np.full(240, 30.0)}, {"d": ""}, "has no unit"),
    ({"d": np.full(240, 30.0)}, {"d": "m/s"}, "is not a pressure"),
    ({"d": np.full(240, -30.0)}, {"d": "m"}, "positive down"),
])
def test_a_depth_channel_must_say_what_it_is(tmp_path: Path, cols, units, message) -> None:
    t = np.arange(0, 120, 0.5)
    path = _with_channel(tmp_path, {"t": t, **cols}, units)
    with pytest.raises(InputError, match=message):
        cal.body_record(open_trial(path), body_depth="depth:d")
    out = tmp_path / "f.toml"
    r = CliRunner().invoke(main, ["calibrate", str(path), "--segment", "20:100", "--out", str(out),
                                  "--body-depth", "depth:d", "--workers", "1"])
    assert r.exit_code == 1, r.output
    err = r.stderr.strip()
    assert message in err and len(err.splitlines()) == 1 and "depth:d" in err, err
    assert not out.exists()


def test_bad_input_one_line_each_nothing_written(tmp_path: Path) -> None:
    path = _trial(tmp_path / "trial", 120.0)
    # a calm stretch: the tow point does not move
    calm = tmp_path / "calm"
    src = open_trial(path)
    with TrialWriter(calm) as w:
        sink = w.source("sim", None, "towsim")
        for name in ("tow_point", "imu", "towed_body"):
            df = src.stream(f"sim/{name}")
            cols = {c: df[c].to_numpy() for c in df.columns}
            if name == "tow_point":
                cols["z"] = np.full(len(cols["t"]), -6.0)
                cols["az"] = np.zeros(len(cols["t"]))
            sink.append(name, cols, src.units(f"sim/{name}"))
    out = tmp_path / "f.toml"
    cases = [
        ([str(calm), "--segment", "20:100"], "nothing excites the tow"),
        ([str(path), "--segment", "20:100", "--params", "vertical_cable.no_such_key"],
         "vertical_cable.no_such_key"),
        ([str(path), "--segment", "20:100", "--params", "vertical_cable.normal_drag",
          "--bounds", "vertical_cable.normal_drag=-5:-1"], "outside the key's range"),
        ([str(path), "--segment", "20:100", "--free-anyway", "tow.speed", "--params",
          "vertical_cable.normal_drag"], "--free-anyway"),
    ]
    for args, message in cases:
        r = CliRunner().invoke(main, ["calibrate", *args, "--out", str(out), "--workers", "1"])
        assert r.exit_code == 1, (args, r.output)
        err = r.stderr.strip()
        assert message in err and len(err.splitlines()) == 1, err
        assert not out.exists() and not (tmp_path / "f-run").exists()
    # --out is required unless --identify-only (a usage error)
    r = CliRunner().invoke(main, ["calibrate", str(path), "--segment", "20:100"])
    assert r.exit_code == 2 and "--out" in r.stderr


# -------------------------------------------------------------------------------------------------
# the bundled simulator: the issue's two cases, and coverage
# -------------------------------------------------------------------------------------------------
towsim = pytest.importorskip("towsim")

# the issue's RUN: `trialkit sim` with the two values (its IMU as the simulator's defaults give it),
# long enough for the 60:200 segment, in an irregular sea; noisy IMUs are the coverage benchmark's
ISSUE_RUN = ["vertical_cable.normal_drag=1.45", "wave_section.bending_stiffness=0.4",
             "run.duration=201", "tow.heave_spectrum=jonswap", "tow.hs=1.0", "tow.tp=6.0"]


@pytest.mark.slow
def test_issue_case_normal_drag_and_bending_stiffness(tmp_path: Path) -> None:
    run = tmp_path / "run"
    args = ["sim", "baseline", "--out", str(run)]
    for s in ISSUE_RUN:
        args += ["--set", s]
    r = CliRunner().invoke(main, args)
    assert r.exit_code == 0, r.output
    out = tmp_path / "fitted.toml"
    r = CliRunner().invoke(main, [
        "calibrate", str(run), "--segment", "60:200", "--config", "baseline", "--params",
        "vertical_cable.normal_drag,wave_section.bending_stiffness", "--out", str(out), "--json"])
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["schema"] == "trialkit.calibrate/1"
    ps = {p["name"]: p for p in doc["parameters"]}
    nd = ps["vertical_cable.normal_drag"]
    assert nd["ci95"][0] <= 1.45 <= nd["ci95"][1], nd
    held = {h["name"]: h for h in doc["held"]}
    if "wave_section.bending_stiffness" in held:
        assert held["wave_section.bending_stiffness"]["reason"]
    else:
        bs = ps["wave_section.bending_stiffness"]
        assert bs["ci95"][0] <= 0.4 <= bs["ci95"][1], bs
    text = out.read_text(encoding="utf-8")
    for name, p in ps.items():
        assert f"# {name} = " in text and p["interval"] in text
    for name in held:
        assert f"# {name} = " in text and "held at its configured value" in text


def _sample_trial(tmp_path: Path) -> Path:
    from trialkit.cli.demo import SAMPLE_FILES, sample_dir

    src = sample_dir()
    trial = tmp_path / "trial"
    r = CliRunner().invoke(main, ["ingest", *[str(src / f) for f in SAMPLE_FILES], "--out",
                                  str(trial)])
    assert r.exit_code == 0, r.output
    r = CliRunner().invoke(main, ["attitude", str(trial), "--imu", "towed_body/towed/imu",
                                  "--smooth"])
    assert r.exit_code == 0, r.output
    return trial


@pytest.mark.slow
def test_the_sample_as_the_demo_calibrates_it(tmp_path: Path) -> None:
    from trialkit.cli.demo import CALIBRATION_PARAMS, CALIBRATION_SEGMENT, VALIDATION_SEGMENTS

    trial = _sample_trial(tmp_path)
    out = tmp_path / "fitted.toml"
    args = ["calibrate", str(trial), "--segment", CALIBRATION_SEGMENT, "--config", "baseline",
            "--out", str(out), "--params", CALIBRATION_PARAMS]
    for v in VALIDATION_SEGMENTS:
        args += ["--validate", v]
    r = CliRunner().invoke(main, [*args, "--json"])
    assert r.exit_code == 0, r.output
    d = json.loads(r.stdout)
    # the fit is consistent with its noise model, and so are both held-out sea states
    assert d["chi2"]["p_value"] > 0.05 and not d["chi2"]["scaled"], d["chi2"]
    assert d["validation_verdict"]["validated"] is True, d["validation_verdict"]["text"]
    assert d["validation_verdict"]["text"].startswith("validated: ")
    # every interval, fitted or held, covers the generating value (datasets/sample/README.md)
    truth = {"vertical_cable.normal_drag": 1.2, "towed_body.moment_rate": -0.045}
    for p in d["parameters"] + [h for h in d["held"] if h.get("ci95")]:
        lo, hi = p["ci95"]
        assert lo <= truth[p["name"]] <= hi, p
    # the GPS mean speed's and the unlogged tow-point depth's uncertainty are in the rows
    sources = {s for seg in d["noise"] for t in seg["targets"].values()
               for s in (t.get("systematic") or {})}
    assert any(s.startswith("tow speed") for s in sources), sources
    assert any(s.startswith("tow-point depth") for s in sources), sources
    fitted = tomllib_loads(out.read_text(encoding="utf-8"))
    comments = [ln for ln in out.read_text(encoding="utf-8").splitlines() if ln.startswith("#")]
    base = towsim.load_config("baseline")
    for key in CALIBRATION_PARAMS.split(","):
        sec, name = key.split(".")
        # written as fitted only when the fit identified (or bounded) it; else held as a comment
        line = next(c for c in comments if c.startswith(f"# {key} = "))
        if "held at its configured value" in line:
            assert fitted[sec][name] == pytest.approx(base[key])
        else:
            assert "[not identified" not in line, line
    assert any(c.startswith("# validation: ") for c in comments)


def tomllib_loads(text: str) -> dict:
    import tomllib

    return tomllib.loads(text)


@pytest.mark.slow
def test_small_coverage(tmp_path: Path) -> None:
    """Three simulated trials of the coverage benchmark: intervals cover, identified within 15 %."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    import bench_calibration_coverage as bench

    results = [bench.run_trial(bench.draw(k), tmp_path, 2) for k in (7, 11, 13)]
    pairs = [p for r in results for p in r["pairs"] if p["status"] in ("fitted", "constrained")]
    assert pairs
    covered = sum(p["covered"] for p in pairs)
    assert covered >= len(pairs) - 1, pairs
    for p in pairs:
        if p["identifiable"]:
            assert p["rel_error"] <= 0.15, p
