"""What calibration runs: a model driven by the measured tow-point motion, and its response.

:class:`Drive` is a simulation's input (tow-point heave and mean speed), :class:`Response` its
output (the towed body's pitch and vertical acceleration); :class:`Model` is what calibration needs
of a simulator, and :class:`TowsimModel` the bundled one, reached through
:mod:`trialkit.simulator.adapter`.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import numpy.typing as npt

from ...errors import ConfigError, TrialkitError
from .. import adapter
from .errors import CalibrationError
from .signals import vertical_acceleration

if TYPE_CHECKING:
    from ..adapter import Config, SimResult

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Drive:
    """The tow-point motion that drives one simulation, on the glider's clock.

    Attributes
    ----------
    t
        Times [s] from the simulation start (0) to its end, uniform.
    heave
        Tow-point heave [m, up], ramped in over the first half of the spin-up.
    speed
        Mean speed over ground [m/s] over the segment.
    t_start
        Glider-clock time [s] of the simulation's t = 0.
    spinup_s
        Simulated time [s] before the segment starts.
    duration_s
        Segment length [s]; the simulation covers spinup_s + duration_s.
    surge
        Tow-point velocity about ``speed`` [m/s, forward] at ``t``, ramped in like the heave
        (``None``: a steady speed).
    tow_depth
        The tow point's mean depth over the segment [m, positive down] where a channel logs it
        (a RUN's tow point, a ``depth`` record); ``None``: the configuration's ``tow.depth``.
    speed_sigma
        1σ [m/s] of ``speed`` (0: known; a RUN's).
    tow_depth_sigma
        1σ [m] of the tow point's mean depth (``tow_depth``'s, or the configured value's).
    depth_offset
        Added to the tow point's mean depth [m] (the noise model's sensitivity runs).
    """

    t: FloatArray
    heave: FloatArray
    speed: float
    t_start: float
    spinup_s: float
    duration_s: float
    surge: FloatArray | None = None
    tow_depth: float | None = None
    speed_sigma: float = 0.0
    tow_depth_sigma: float = 0.0
    depth_offset: float = 0.0

    @property
    def velocity(self) -> FloatArray:
        """The tow point's along-track velocity [m/s] at :attr:`t`: the mean speed plus the surge."""
        v = np.full(len(self.t), self.speed)
        return v if self.surge is None else v + self.surge

    @property
    def window(self) -> tuple[float, float]:
        """Comparison window [s] in simulation time."""
        return self.spinup_s, self.spinup_s + self.duration_s


@dataclass(frozen=True)
class Response:
    """A model's towed-body response, in simulation time [s] from the drive's t = 0.

    ``pitch`` [rad] at ``t_pitch``, vertical acceleration ``accel`` [m/s², up, as an IMU on the
    body reads it] at ``t_accel``, the tow point's vertical acceleration ``tow_accel`` [m/s²] at
    ``t_pitch``, and the model's own compute time ``wall_s`` [s]. A model that has them also
    gives, at ``t_pitch``, the towed body's depth ``depth`` [m, positive down], the lead fish's
    ``lead_depth`` [m, positive down] and the tow tension ``tension`` [N], and at ``t_accel`` the
    pitch rate ``pitch_rate`` [rad/s] as the body's gyro reads it (``None`` otherwise: the pitch is
    then differentiated).

    Attributes
    ----------
    t_pitch
        Times [s] of ``pitch`` and ``tow_accel``.
    pitch
        The towed body's pitch [rad].
    t_accel
        Times [s] of ``accel`` (the IMU's samples).
    accel
        The towed body's vertical acceleration [m/s², up], as its IMU reads it.
    tow_accel
        The tow point's vertical acceleration [m/s², up] at ``t_pitch``.
    wall_s
        The model's compute time for the run [s].
    depth, lead_depth
        The towed body's and the lead fish's depth [m, positive down] at ``t_pitch`` (``None`` when the
        model does not give them).
    tension
        The tow tension [N] at ``t_pitch`` (``None`` when not given).
    pitch_rate
        The pitch rate [rad/s] at ``t_accel`` as the body's gyro reads it (``None``: differentiated).
    """

    t_pitch: FloatArray
    pitch: FloatArray
    t_accel: FloatArray
    accel: FloatArray
    tow_accel: FloatArray
    wall_s: float = 0.0
    depth: FloatArray | None = None
    lead_depth: FloatArray | None = None
    tension: FloatArray | None = None
    pitch_rate: FloatArray | None = None


class Model(Protocol):
    """What calibration needs of a simulator (picklable: it travels to worker processes).

    :class:`TowsimModel` is the real one; tests may use a simpler stand-in.
    """

    def value(self, name: str) -> float:
        """Current value of a parameter (the starting point).

        Parameters
        ----------
        name
            The parameter (a configuration key); its value is in the key's unit.
        """
        ...

    def check(self, values: Mapping[str, float]) -> None:
        """Raise :class:`ConfigError` if a parameter set is not a valid configuration.

        Parameters
        ----------
        values
            Parameter → value (each key's unit).
        """
        ...

    def run(self, values: Mapping[str, float], drive: Drive) -> Response:
        """Simulate with ``values`` under ``drive``.

        Parameters
        ----------
        values
            Parameter → value (each key's unit); the others keep their starting values.
        drive
            The tow-point motion.
        """
        ...


def run_task(task: tuple[Model, Mapping[str, float], Drive]) -> Response | str:
    """One simulation, as a worker runs it (:class:`trialkit.simulator.parallel.Runner`).

    Parameters
    ----------
    task
        ``(model, parameter values, drive)``.

    Returns
    -------
    Response or str
        The response, or, when the parameter set cannot be simulated, the one-line reason.
    """
    model, values, drive = task
    try:
        return model.run(values, drive)
    except TrialkitError as e:
        return str(e)


def ok(r: Response | str) -> Response:
    """The response of a :func:`run_task` that must have succeeded (else :class:`CalibrationError`).

    Parameters
    ----------
    r
        What :func:`run_task` returned.
    """
    if isinstance(r, str):
        raise CalibrationError(f"simulation failed: {r}")
    return r


class TowsimModel:
    """The bundled simulator (:mod:`towsim`) as a calibration model.

    The configuration keeps its inheritances (:func:`adapter.config_tree`): a fitted key that
    others copy changes them too (the wave section's cable properties copy the vertical cable's
    unless the configuration sets them), exactly as ``--set`` on the configuration would, so a
    fit of ``vertical_cable.normal_drag`` means what a RUN made with ``--set
    vertical_cable.normal_drag=…`` means.

    Parameters
    ----------
    config
        A ``towsim`` configuration (bundled name, TOML path, mapping or ``towsim.Config``).
    """

    def __init__(self, config: Any) -> None:
        cfg = adapter.load_config(config)
        self.config: dict[str, Any] = adapter.config_tree(config)
        self.name = cfg.name
        self._resolved = cfg
        self._own_imu_rate = float(cfg["run.imu_rate"])

    def _get(self, key: str) -> Any:
        return self._resolved[key]

    def sampled_like(self, imu_rate: float) -> TowsimModel:
        """The same model with its IMU sampled at ``imu_rate`` [Hz], the trial's own IMU rate.

        The simulator's IMU takes every k-th sample of the dynamics, so whatever the towed body
        does above half its rate aliases into the record; sampling the simulated IMU as the trial's
        was sampled makes the two alias alike (a RUN's is sampled the same way; an anti-aliased
        sea-trial IMU at tens of Hz sees nothing of the kind in the wave band).

        Parameters
        ----------
        imu_rate
            The trial's towed-body IMU rate [Hz].
        """
        tree = {s: dict(v) for s, v in self.config.items()}
        tree["run"]["imu_rate"] = float(imu_rate)
        out = TowsimModel.__new__(TowsimModel)
        out.config, out.name = tree, self.name
        out._resolved = adapter.load_config(tree, name=self.name)
        out._own_imu_rate = self._own_imu_rate
        return out

    def _cfg(self, values: Mapping[str, float], drive: Drive | None = None, *,
             quiet: bool = False) -> Config:
        extra: dict[str, Any] = {k: float(v) for k, v in values.items()}
        if quiet:  # fit runs: a noise-free IMU (the measured noise floor is added to its PSDs)
            extra.update(adapter.NOISE_FREE_IMU)
        if drive is not None:
            extra.update({adapter.TOW_SPEED: drive.speed, adapter.RUN_DURATION: float(drive.t[-1]),
                          adapter.TOW_RAMP_TIME: 0.0, adapter.RUN_ANALYSIS_START: drive.spinup_s})
            if drive.tow_depth is not None or drive.depth_offset:
                depth = (float(self._get(adapter.TOW_DEPTH)) if drive.tow_depth is None
                         else drive.tow_depth)
                extra[adapter.TOW_DEPTH] = depth + drive.depth_offset
        return adapter.load_config(self.config, extra, name=self.name)

    def value(self, name: str) -> float:
        """The starting value of a parameter.

        Parameters
        ----------
        name
            A configuration key (``"vertical_cable.normal_drag"``).

        Returns
        -------
        float
            Its value, in the key's unit (towsim schema, SI).

        Raises
        ------
        ConfigError
            Not a configuration key, or not a number.
        """
        sec, _, key = name.partition(".")
        if sec not in self.config or key not in self.config[sec]:
            adapter.load_config(self.config, {name: 0})
        v = self._get(name)
        if isinstance(v, bool) or not isinstance(v, int | float):
            raise ConfigError(f"{name} = {v!r}: not a number, cannot be fitted")
        return float(v)

    def check(self, values: Mapping[str, float]) -> None:
        """Raise :class:`ConfigError` unless ``values`` make a valid configuration.

        Parameters
        ----------
        values
            Configuration key → value (the key's unit).
        """
        self._cfg(values)

    def key_range(self, name: str) -> tuple[float | None, float | None, bool, str]:
        """The key's valid range as the simulator's schema states it (:func:`adapter.key_range`).

        Parameters
        ----------
        name
            The configuration key.
        """
        return adapter.key_range(name)

    def limit(self, name: str, lo: float, hi: float) -> tuple[float, float]:
        """Narrow physical bounds by the configuration's cross-key rules.

        A sinker or the lead fish cannot weigh more in water than in air; the body cannot be
        lighter than nothing.

        Parameters
        ----------
        name
            The configuration key.
        lo, hi
            Its physical bounds (the key's unit: N for the weights).
        """
        g = float(self._get(adapter.GRAVITY))
        if name == "wave_section.sinker_net_weight":
            hi = min(hi, float(self._get("wave_section.item_mass")) * g)
        elif name == "lead_fish.wet_weight":
            hi = min(hi, float(self._get("lead_fish.mass")) * g)
        elif name == "towed_body.net_buoyancy":
            lo = max(lo, -float(self._get("towed_body.mass")) * g)
        return lo, hi

    def simulate(self, values: Mapping[str, float], drive: Drive, *,
                 quiet: bool = False) -> SimResult:
        """Run towsim under the drive; returns its ``SimResult``.

        Parameters
        ----------
        values
            Configuration key → value (the key's unit).
        drive
            The tow-point motion.
        quiet
            An IMU without noise or bias.
        """
        cfg = self._cfg(values, drive, quiet=quiet)
        motion = adapter.tow_motion(drive.t, drive.heave, drive.velocity)
        try:
            return adapter.simulate(cfg, motion=motion)
        except ConfigError as e:
            raise CalibrationError(f"simulation failed: {e}") from None

    def run(self, values: Mapping[str, float], drive: Drive) -> Response:
        """Simulate with a noise-free IMU; the towed body's response.

        Parameters
        ----------
        values
            Configuration key → value (the key's unit).
        drive
            The tow-point motion.
        """
        t0 = time.perf_counter()
        res = self.simulate(values, drive, quiet=True)
        return response_from_streams(res.streams, wall_s=time.perf_counter() - t0)

    def fitted_config(self, values: Mapping[str, float], speed: float,
                      tow_depth: float | None = None) -> Config:
        """The configuration with fitted ``values`` and the segment's mean tow speed.

        Its IMU rate is the starting configuration's own (not the trial's, :meth:`sampled_like`).

        Parameters
        ----------
        values
            Configuration key → fitted value (the key's unit).
        speed
            Tow speed [m/s].
        tow_depth
            The tow point's logged mean depth [m, positive down]; ``None`` keeps the configured.
        """
        extra = {**values, adapter.TOW_SPEED: speed, "run.imu_rate": self._own_imu_rate}
        if tow_depth is not None:
            extra[adapter.TOW_DEPTH] = tow_depth
        return self._cfg(extra)


def _cols(streams: Mapping[str, Any], name: str) -> dict[str, FloatArray]:
    s = streams[name] if name in streams else streams[name.removeprefix("sim/")]
    cols = s[0] if isinstance(s, tuple) else s
    if hasattr(cols, "to_dict") and hasattr(cols, "columns"):
        return {c: np.asarray(cols[c], dtype=np.float64) for c in cols.columns}
    return {k: np.asarray(v, dtype=np.float64) for k, v in dict(cols).items()}


def response_from_streams(streams: Mapping[str, Any], wall_s: float = 0.0) -> Response:
    """The towed-body :class:`Response` from a RUN's streams.

    Pitch and depth (−z) from ``sim/towed_body``, the IMU-derived vertical acceleration (as
    :func:`trialkit.simulator.calibrate.records.body_record` reads a measured IMU) and the pitch
    rate (``gyro_y``) from ``sim/imu``, the tow point's vertical acceleration from
    ``sim/tow_point``, the lead fish's depth from ``sim/lead_fish`` and the tow tension from
    ``sim/tension`` where present.

    Parameters
    ----------
    streams
        Stream name (with or without ``sim/``) → columns (``t`` [s], ``pitch`` [rad], ``accel_*``
        [m/s²], ``az`` [m/s²]), a table, or ``(columns, units)``.
    wall_s
        The run's compute time [s].
    """
    body = _cols(streams, "sim/towed_body")
    imu = _cols(streams, "sim/imu")
    tow = _cols(streams, "sim/tow_point")
    pitch_at_imu = np.interp(imu["t"], body["t"], body["pitch"])
    a_up = vertical_acceleration(imu["accel_x"], imu["accel_z"], pitch_at_imu,
                                 accel_y=imu.get("accel_y", 0.0))
    tb = body["t"]
    depth = -body["z"] if "z" in body else None
    lead = tension = None
    if "sim/lead_fish" in streams or "lead_fish" in streams:
        lf = _cols(streams, "sim/lead_fish")
        lead = -np.interp(tb, lf["t"], lf["z"])
    if "sim/tension" in streams or "tension" in streams:
        tt = _cols(streams, "sim/tension")
        tension = np.interp(tb, tt["t"], tt["tow_tension"])
    rate = imu.get("gyro_y")
    return Response(tb, body["pitch"], imu["t"], a_up, np.interp(tb, tow["t"], tow["az"]), wall_s,
                    depth, lead, tension, rate)


__all__ = ["Drive", "Model", "Response", "TowsimModel", "ok", "response_from_streams", "run_task"]
