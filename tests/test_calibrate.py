"""Calibration machinery against a stand-in model (a damped oscillator), without the simulator.

The stand-in turns the tow point's heave acceleration into towed-body pitch (second order) and
vertical acceleration (first-order low-pass), so recovery, uncertainty, flat directions, clock
alignment and heave reconstruction can be checked exactly and fast.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
import scipy.signal

from trialkit.errors import ConfigError, InputError
from trialkit.simulator import calibrate as cal
from trialkit.store import TrialWriter, open_trial

G = 9.80665
TRUE = {"osc.omega": 1.3, "osc.zeta": 0.25, "osc.gain": 0.004, "osc.mean": 0.03,
        "osc.accel_gain": 0.02}


def _waves(t: np.ndarray, seed: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Irregular heave [m] and its acceleration [m/s²]: 30 sines around 0.14 Hz."""
    rng = np.random.default_rng(seed)
    f = np.linspace(0.08, 0.3, 30)
    a = 0.25 * np.exp(-0.5 * ((f - 0.14) / 0.03) ** 2)
    ph = rng.uniform(0, 2 * np.pi, len(f))
    arg = 2 * np.pi * f[None, :] * t[:, None] + ph
    z = (a * np.sin(arg)).sum(axis=1)
    acc = -(a * (2 * np.pi * f) ** 2 * np.sin(arg)).sum(axis=1)
    return z, acc


class Oscillator:
    """θ'' + 2ζω θ' + ω²(θ − θ_mean) = −gain·ω²·a_tow;  a_body = accel_gain·lowpass(a_tow)."""

    def __init__(self, start: Mapping[str, float]) -> None:
        self.start = dict(start)

    def value(self, name: str) -> float:
        if name not in self.start:
            raise ConfigError(f"unknown configuration key {name!r}")
        return self.start[name]

    def check(self, values: Mapping[str, float]) -> None:
        for k in values:
            self.value(k)

    def respond(self, p: Mapping[str, float], t: np.ndarray, a_tow: np.ndarray):
        w, z = p["osc.omega"], p["osc.zeta"]
        sys = scipy.signal.lti([-p["osc.gain"] * w * w], [1.0, 2 * z * w, w * w])
        _, th, _ = scipy.signal.lsim(sys, a_tow, t)
        low = scipy.signal.lti([1.0], [0.8, 1.0])
        _, ab, _ = scipy.signal.lsim(low, a_tow, t)
        return th + p["osc.mean"], p["osc.accel_gain"] * ab

    def run(self, values: Mapping[str, float], drive: cal.Drive) -> cal.Response:
        p = {**self.start, **values}
        t = drive.t
        dt = t[1] - t[0]
        a_tow = np.gradient(np.gradient(drive.heave, dt), dt)
        th, ab = self.respond(p, t, a_tow)
        return cal.Response(t, th, t, ab, a_tow)


def _trial(path: Path, duration: float = 200.0, *, noise: float = 0.002, seed: int = 1,
           offset: float = 0.0) -> Path:
    """A RUN-shaped trial whose towed body follows the oscillator with TRUE parameters."""
    t = np.arange(0, duration, 0.05)
    z, acc = _waves(t)
    th, ab = Oscillator(TRUE).respond(TRUE, t, acc)
    rng = np.random.default_rng(seed)
    th_meas = th + rng.normal(0, math.radians(0.05), len(t))
    big = ab + G
    fx = np.sin(th) * big + rng.normal(0, noise, len(t))
    fz = -np.cos(th) * big + rng.normal(0, noise, len(t))
    zeros = np.zeros_like(t)
    pos = {"t": t, "x": t * 1.0, "z": -6 + z, "vx": zeros + 1.0, "vz": zeros, "ax": zeros,
           "az": acc, "pitch": zeros, "speed": zeros + 1.0}
    units = {"x": "m", "z": "m", "vx": "m/s", "vz": "m/s", "ax": "m/s^2", "az": "m/s^2",
             "pitch": "rad", "speed": "m/s"}
    with TrialWriter(path) as w:
        sink = w.source("sim", None, "towsim")
        sink.append("tow_point", pos, units)
        sink.append("towed_body", {**pos, "t": t - offset, "pitch": th_meas, "az": ab}, units)
        sink.append("imu", {"t": t - offset, "gyro_x": zeros, "gyro_y": zeros, "gyro_z": zeros,
                            "accel_x": fx, "accel_y": zeros, "accel_z": fz},
                    {"gyro_x": "rad/s", "gyro_y": "rad/s", "gyro_z": "rad/s",
                     "accel_x": "m/s^2", "accel_y": "m/s^2", "accel_z": "m/s^2"})
    return path


# -------------------------------------------------------------------------------------------------
def test_heave_from_acceleration_recovers_wave_heave() -> None:
    fs = 10.0
    t = np.arange(0, 600, 1 / fs)
    z, acc = _waves(t)
    # a bias and a slow drift that a naive double integral would turn into metres
    rng = np.random.default_rng(0)
    meas = acc + 0.02 + 0.001 * np.sin(2 * np.pi * 0.003 * t) + rng.normal(0, 0.01, len(t))
    h = cal.heave_from_acceleration(meas, fs, f_highpass=0.04)
    inner = slice(int(60 * fs), int(540 * fs))
    err = np.std(h[inner] - (z[inner] - z[inner].mean()))
    assert err < 0.05 * np.std(z)


def test_vertical_acceleration_at_rest_and_tilted() -> None:
    assert cal.vertical_acceleration(0.0, -G, 0.0) == pytest.approx(0.0, abs=1e-12)
    th = math.radians(10)
    # a tilted IMU at rest reads gravity projected on its axes
    assert cal.vertical_acceleration(G * math.sin(th), -G * math.cos(th), th) == pytest.approx(
        0.0, abs=1e-12)


def test_correlation_lag_finds_a_known_delay() -> None:
    fs = 10.0
    t = np.arange(0, 300, 1 / fs)
    _, acc = _waves(t)
    _, acc_late = _waves(t - 2.37)
    s, sigma, rho = cal.correlation_lag(acc, acc_late, fs, 10.0)
    # acc_late(t) = acc(t - 2.37): corr(x(t), y(t - s)) peaks at s = -2.37
    assert s == pytest.approx(-2.37, abs=0.03)
    assert 0 < sigma < 0.1 and rho > 0.99


def test_parse_segment() -> None:
    assert cal.parse_segment("10:70", 100.0) == (110.0, 170.0)
    t0, t1 = cal.parse_segment("2026-01-01T00:00:00Z/2026-01-01T00:01:00Z", 1.7e9)
    assert t1 - t0 == 60.0
    with pytest.raises(InputError):
        cal.parse_segment("70:10")


def test_recovers_oscillator_parameters_from_a_trial(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial"))
    names = ["osc.omega", "osc.zeta", "osc.gain", "osc.mean"]
    start = {**TRUE, "osc.omega": 1.0, "osc.zeta": 0.4, "osc.gain": 0.003, "osc.mean": 0.05}
    bounds = {"osc.omega": (0.3, 5.0), "osc.zeta": (0.02, 2.0), "osc.gain": (1e-4, 0.1),
              "osc.mean": (-0.2, 0.2)}
    # the synthetic towed body's IMU is mounted true: state a 0.1° alignment, not the default 0.25°
    res = cal.calibrate(trial, "40:160", model=Oscillator(start), params=names, bounds=bounds,
                        workers=1, validate=["20:100"],
                        noise=cal.NoiseOptions(sigma_alignment=math.radians(0.1)))
    assert res.converged
    assert res.clock.method == "same clock"
    for p in res.parameters:
        assert p.identifiable, p
        assert abs(p.value / TRUE[p.name] - 1) < 0.10, p
        assert p.ci95[0] <= TRUE[p.name] <= p.ci95[1], p
    assert res.fit.after["cost"] < res.fit.before["cost"]
    assert abs(res.fit.after["pitch_mean"]) < abs(res.fit.before["pitch_mean"])
    assert res.validation[0].after["cost"] < res.validation[0].before["cost"]
    assert res.evaluations > len(names)
    d = res.to_dict()
    assert set(d["fit"]["before"]) >= set(cal.TARGETS)


def test_flat_direction_is_reported(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 160.0))
    # accel_gain acts only through accel_psd; with that weight 0 the data cannot see it at all
    names = ["osc.mean", "osc.accel_gain"]
    res = cal.calibrate(trial, "30:150", model=Oscillator(TRUE), params=names,
                        bounds={"osc.mean": (-0.2, 0.2), "osc.accel_gain": (1e-3, 1.0)},
                        weights="accel_psd=0", workers=1,
                        noise=cal.NoiseOptions(sigma_alignment=math.radians(0.1)))
    byname = {p.name: p for p in [*res.parameters, *res.held]}
    assert byname["osc.mean"].identifiable
    assert not byname["osc.accel_gain"].identifiable
    assert any("osc.accel_gain" in f["components"] for f in res.flat_directions)
    # it is held, not fitted: the reason says so and names the target that would identify it
    (held,) = res.held
    assert held.name == "osc.accel_gain" and held.verdict == "not identified"
    assert held.would_identify() == "accel_psd"
    assert "osc.accel_gain" not in res.fitted_values


def test_clock_offset_by_cross_correlation(tmp_path: Path) -> None:
    path = _trial(tmp_path / "trial", 200.0, offset=0.0)
    trial = open_trial(path)
    gl = cal.glider_record(trial)
    bo = cal.body_record(trial)
    # shift the towed body's recorder by 3.2 s and give it its own clock
    bo.t_acc = bo.t_acc - 3.2
    bo.t_pitch = bo.t_pitch - 3.2
    bo.clock = "towed"
    model = Oscillator(TRUE)

    def reference() -> dict[str, np.ndarray]:
        d = cal.make_drive(gl, 40.0, 160.0)
        r = model.run({}, d)
        ts = cal.uniform_grid(40.0, 160.0, 10.0) - d.t_start
        return {"accel": cal.resample(r.t_accel, r.accel, ts),
                "pitch": cal.resample(r.t_pitch, r.pitch, ts)}

    off = cal.align(gl, bo, 40.0, 160.0, reference=reference)
    assert off.method.startswith("xcorr")
    assert off.offset_s == pytest.approx(3.2, abs=max(3 * off.uncertainty_s, 0.05))
    assert cal.align(gl, bo, 40.0, 160.0, offset=1.5).offset_s == 1.5


def test_bad_input_is_one_clear_error(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 120.0))
    m = Oscillator(TRUE)
    with pytest.raises(InputError, match="outside"):
        cal.calibrate(trial, "100:200", model=m, params=["osc.mean"],
                      bounds={"osc.mean": (-1, 1)}, workers=1)
    with pytest.raises(ConfigError, match="exclude its starting value"):
        cal.calibrate(trial, "20:100", model=m, params=["osc.mean"],
                      bounds={"osc.mean": (0.5, 1)}, workers=1)
    with pytest.raises(ConfigError, match="no physical bounds"):
        cal.calibrate(trial, "20:100", model=m, params=["osc.mean"], workers=1)
    with pytest.raises(ConfigError, match="unknown target"):
        cal.calibrate(trial, "20:100", model=m, params=["osc.mean"],
                      bounds={"osc.mean": (-1, 1)}, weights="pitch=1", workers=1)
    with TrialWriter(tmp_path / "empty") as w:
        w.source("x", None, "csv").append("", {"t": np.arange(10.0), "a": np.zeros(10)}, {})
    with pytest.raises(InputError, match="`glider`"):
        cal.calibrate(open_trial(tmp_path / "empty"), "0:5", model=m, params=["osc.mean"],
                      bounds={"osc.mean": (-1, 1)}, workers=1)


def test_dask_cluster_gives_the_local_fit(tmp_path: Path) -> None:
    distributed = pytest.importorskip("dask.distributed")
    trial = open_trial(_trial(tmp_path / "trial", 160.0))
    kw = dict(model=Oscillator({**TRUE, "osc.omega": 1.1, "osc.mean": 0.05}),
              params=["osc.omega", "osc.mean"],
              bounds={"osc.omega": (0.3, 5.0), "osc.mean": (-0.2, 0.2)})
    local = cal.calibrate(trial, "30:150", workers=1, **kw)
    with distributed.LocalCluster(n_workers=1, threads_per_worker=2, processes=False,
                                  protocol="tcp", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = cal.calibrate(trial, "30:150", engine="dask",
                               scheduler=cluster.scheduler_address, **kw)
    assert remote.engine.startswith("dask at tcp://127.0.0.1")
    assert remote.fitted_values == local.fitted_values
    assert remote.fit.after == local.fit.after


def test_non_convergence_is_one_clear_error_and_writes_nothing(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 120.0))
    start = {**TRUE, "osc.omega": 0.8, "osc.zeta": 0.6}
    with pytest.raises(cal.CalibrationError, match=r"did not converge.*`max_evals`"):
        cal.calibrate(trial, "20:110", model=Oscillator(start), params=["osc.omega", "osc.zeta"],
                      bounds={"osc.omega": (0.3, 5.0), "osc.zeta": (0.02, 2.0)}, workers=1,
                      max_evals=4, scan=0).write(tmp_path / "fitted.toml")
    assert not (tmp_path / "fitted.toml").exists()


def test_only_a_towsim_fit_can_be_written(tmp_path: Path) -> None:
    trial = open_trial(_trial(tmp_path / "trial", 120.0))
    res = cal.calibrate(trial, "20:100", model=Oscillator(TRUE), params=["osc.mean"],
                        bounds={"osc.mean": (-0.2, 0.2)}, workers=1, scan=0)
    assert res.converged and res.fitted_config is None and res.run is None
    with pytest.raises(cal.CalibrationError, match="bundled simulator"):
        res.write(tmp_path / "fitted.toml")
    assert not (tmp_path / "fitted.toml").exists()
    assert not (tmp_path / "fitted-run").exists()
