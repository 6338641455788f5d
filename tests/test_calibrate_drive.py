"""The tow-point drive of a calibration: heave, and the surge a wave glider's tow point has.

A wave glider's submerged glider surges by more than its mean speed (backwards for part of each
wave) and its speed swings with the wave groups; a drive at the mean speed alone halves the towed
body's pitch. These tests check the surge's reconstruction from the glider's IMU and GPS, and that
the drive built from a whole-system (glider-mode) RUN reproduces the towed body it towed.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from trialkit.simulator import adapter
from trialkit.simulator import calibrate as cal
from trialkit.simulator.calibrate.features import make_drive
from trialkit.simulator.calibrate.model import TowsimModel
from trialkit.simulator.calibrate.records import glider_record
from trialkit.store import open_trial

G = 9.80665


def _surge(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A glider-like along-track velocity [m/s] and its acceleration [m/s²]: a mean of 0.3 m/s,
    a wave-group swing at 0.012 Hz and wave-band surge (20 sines, 0.1–0.3 Hz) of 0.4 m/s std."""
    rng = np.random.default_rng(5)
    f = np.linspace(0.1, 0.3, 20)
    a = np.full(20, 0.4 * math.sqrt(2 / 20))
    ph = rng.uniform(0, 2 * np.pi, 20)
    w = 2 * np.pi * f
    v = 0.3 + 0.12 * np.sin(2 * np.pi * 0.012 * t) + (a * np.sin(np.outer(t, w) + ph)).sum(1)
    acc = (0.12 * 2 * np.pi * 0.012 * np.cos(2 * np.pi * 0.012 * t)
           + (a * w * np.cos(np.outer(t, w) + ph)).sum(1))
    return v, acc


def test_surge_from_acceleration_and_gps() -> None:
    fs = 10.0
    t = np.arange(0, 600, 1 / fs)
    v, acc = _surge(t)
    rng = np.random.default_rng(1)
    meas = acc + 0.01 + rng.normal(0, 0.01, len(t))  # a bias and white noise [m/s²]
    # the float's GPS: the slow part right, the wave band not (the umbilical), plus noise
    gps = 0.3 + 0.12 * np.sin(2 * np.pi * 0.012 * t) + rng.normal(0, 0.05, len(t))
    inner = slice(int(60 * fs), int(540 * fs))
    both = cal.surge_from_acceleration(meas, fs, f_highpass=0.04, gps=gps)
    assert np.mean(both) == pytest.approx(np.mean(gps), abs=1e-9)
    assert np.std(both[inner] - v[inner]) < 0.05 * np.std(v)
    # the accelerometer alone keeps the wave band but not the wave-group swing nor the mean
    alone = cal.surge_from_acceleration(meas, fs, f_highpass=0.04)
    assert np.mean(alone) == pytest.approx(0.0, abs=1e-9)
    assert np.std(alone[inner] - (v[inner] - 0.3)) > 0.15 * np.std(v)


def test_along_track_acceleration_at_rest_and_tilted() -> None:
    assert cal.along_track_acceleration(0.0, -G, 0.0) == pytest.approx(0.0, abs=1e-12)
    th = math.radians(12)
    # a pitched IMU at rest reads gravity on its forward axis too: no horizontal acceleration
    assert cal.along_track_acceleration(G * math.sin(th), -G * math.cos(th), th) == pytest.approx(
        0.0, abs=1e-12)
    # surging at 0.5 m/s² while pitched
    fx = 0.5 * math.cos(th) + G * math.sin(th)
    fz = 0.5 * math.sin(th) - G * math.cos(th)
    assert cal.along_track_acceleration(fx, fz, th) == pytest.approx(0.5, abs=1e-12)


def test_tow_motion_may_move_backwards() -> None:
    t = np.arange(0, 10, 0.1)
    m = adapter.tow_motion(t, 0.1 * np.sin(t), 0.2 + 0.5 * np.sin(t))
    assert float(np.min(m.speed)) < 0


@pytest.mark.slow
def test_drive_from_a_glider_run_reproduces_its_towed_body(tmp_path: Path) -> None:
    """The whole system in a JONSWAP sea (the sample's stretch II); the calibration's drive built
    from its RUN (tow point heave and velocity) reproduces the towed body's pitch; the mean speed
    alone gives about half of it."""
    sea = {"tow.speed": 0.25, "sea.spectrum": "jonswap", "sea.hs": 1.3, "sea.tp": 7.5,
           "sea.gamma": 3.3, "sea.seed": 20261215, "run.duration": 140.0}
    res = adapter.simulate(adapter.load_config("baseline", {"tow.mode": "glider", **sea}))
    tr = open_trial(adapter.write_run(res, tmp_path / "run"))
    gl = glider_record(tr)
    assert gl.velocity is not None and gl.t_velocity is not None
    assert float(np.min(gl.velocity[gl.t_velocity > 30])) < 0  # it moves backwards at times
    t0, t1 = gl.origin + 40.0, gl.origin + 140.0
    drive = make_drive(gl, t0, t1)
    tp = tr.stream("sim/tow_point")
    depth = float(-tp["z"][tp["t"] > 30].mean())  # the submerged glider's tow point
    model = TowsimModel(adapter.load_config("baseline", {**sea, "tow.depth": depth}))
    body = tr.stream("sim/towed_body")
    sel = (body["t"] >= 40.0) & (body["t"] <= 140.0)
    want = float(np.std(body["pitch"][sel]))

    def pitch_std(d: object) -> float:
        r = model.run({}, d)  # type: ignore[arg-type]
        ts = r.t_pitch + drive.t_start - gl.origin
        m = (ts >= 40.0) & (ts <= 140.0)
        return float(np.std(r.pitch[m]))

    assert pitch_std(drive) == pytest.approx(want, rel=0.05)
    from dataclasses import replace

    assert pitch_std(replace(drive, surge=None)) < 0.7 * want


def test_drive_uncertainties_stated_for_a_sea_trial_known_for_a_run() -> None:
    """A sea trial's mean speed is the float's GPS, √2·σ/T off the tow point's; its tow-point
    depth is the configured one (±0.5 m) unless a channel logs it; a RUN knows both."""
    from trialkit.simulator.calibrate.features import drive_sigmas
    from trialkit.simulator.calibrate.model import Drive
    from trialkit.simulator.calibrate.records import GliderRecord
    from trialkit.simulator.calibrate.residuals import NoiseOptions

    t = np.arange(0.0, 300.0, 0.1)
    z = np.zeros_like(t)
    drive = Drive(t, z, 0.3, 0.0, 120.0, 120.0)
    opts = NoiseOptions()
    sea = GliderRecord(t, z, t, z + 0.3)
    got = drive_sigmas(sea, drive, opts)
    assert got["speed_sigma"] == pytest.approx(math.sqrt(2) * 0.5 / 120.0)
    assert got["tow_depth_sigma"] == opts.sigma_tow_depth == 0.5
    logged = drive_sigmas(sea, replace_drive(drive, tow_depth=6.4), opts)
    assert logged["tow_depth_sigma"] == opts.sigma_depth_sensor
    run = GliderRecord(t, z, t, z + 0.3, t_velocity=t, velocity=z + 0.3)
    assert drive_sigmas(run, drive, opts) == {"speed_sigma": 0.0, "tow_depth_sigma": 0.0}


def replace_drive(drive, **kw):  # type: ignore[no-untyped-def]
    from dataclasses import replace

    return replace(drive, **kw)
