"""What the trial measured: the glider's and the towed body's records, read from a :class:`Trial`.

:func:`glider_record` finds the glider's vertical acceleration, speed over ground and (when given) a
tow-point depth record; :func:`body_record` the towed body's pitch and vertical acceleration, and
the slow channels that pin the steady tow (:func:`channel_record`): the towed body's depth (from a
pressure sensor, or a depth channel), the lead fish's depth and the tow tension, where logged. A
simulator RUN needs no mapping (its ``sim/tow_point``, ``sim/imu``, ``sim/towed_body``,
``sim/lead_fish`` and ``sim/tension`` streams); a sea trial with several candidate streams names them
(``glider``, ``imu``, ``pitch``, ``depth``, ``body_depth``, ``lead_depth``, ``tension``). Every value
is converted to SI through :mod:`trialkit.units`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from ...errors import InputError
from ...spans import parse_span, split_address
from ...store import Trial
from ...units import normalise, si_unit, to_si
from .signals import DEFAULT_HIGHPASS_HZ, along_track_acceleration, vertical_acceleration

FloatArray = npt.NDArray[np.float64]

PRESSURE_COLUMNS: tuple[str, ...] = ("fluid_pressure", "press_abs", "Press", "pressure")
"""Columns read as the towed body's pressure when none is named: ROS ``sensor_msgs/FluidPressure``
``fluid_pressure`` [Pa], MAVLink ``SCALED_PRESSURE*.press_abs`` [hPa], DataFlash ``BARO.Press``
[Pa], or a CSV ``pressure`` column (with its unit)."""


@dataclass(frozen=True)
class ChannelRecord:
    """One slow channel of the trial (depth, pressure or tension), in SI, on its recorder's clock.

    Attributes
    ----------
    t
        Sample times [s].
    values
        Samples in SI: pressure [Pa] (``kind="pressure"``), depth [m, positive down]
        (``kind="depth"``) or force [N] (``kind="force"``).
    kind
        ``"pressure"``, ``"depth"`` or ``"force"``.
    address
        ``STREAM:CHANNEL`` it came from (a RUN's ``sim/towed_body:z`` is read as −z).
    unit
        The unit stored in the trial.
    """

    t: FloatArray
    values: FloatArray
    kind: str
    address: str
    unit: str


def _kind_of(unit: str) -> str | None:
    try:
        si = si_unit(unit)
    except KeyError:
        return None
    return {"Pa": "pressure", "m": "depth", "N": "force"}.get(si)


def channel_record(trial: Trial, address: str, *, what: str, expect: tuple[str, ...],
                   param: str) -> ChannelRecord:
    """Read one slow channel and check that its unit is one calibration can use.

    Parameters
    ----------
    trial
        The trial.
    address
        ``STREAM:CHANNEL``; a depth [m] is positive down.
    what
        What the channel is, for messages (``"towed-body depth"``).
    expect
        The kinds accepted (``("pressure", "depth")`` or ``("force",)``).
    param
        The parameter the address came from, named in errors.

    Raises
    ------
    InputError
        No such channel, a channel without a unit or with a unit of another quantity, or a depth
        channel whose mean is above the surface (not positive down).
    """
    key, ch = split_address(address, parameter=param)
    try:
        key = trial.resolve(key)
        unit = trial.units(key)[ch]
    except KeyError:
        raise InputError(trial.path, f"`{param}` {address!r}",
                         f"no channel {ch!r} in stream {key!r}") from None
    except InputError as e:
        raise InputError(trial.path, f"`{param}` {address!r}", e.expected) from None
    wanted = " or ".join({"pressure": "a pressure (Pa, hPa, mbar, bar)", "depth":
                          "a depth (m, positive down)", "force": "a force (N)"}[k] for k in expect)
    if not normalise(unit):
        raise InputError(trial.path, f"{what} channel {key}:{ch}",
                         f"has no unit; expected {wanted} (give the unit in the source, e.g. a CSV "
                         "header 'depth [m]')")
    kind = _kind_of(unit)
    if kind not in expect:
        raise InputError(trial.path, f"{what} channel {key}:{ch}",
                         f"unit {unit!r} is not {wanted}")
    t = _t(trial, key)
    v = _si(trial, key, ch)
    if kind == "depth" and key.startswith("sim/") and ch == "z":
        v = -v  # a RUN's z is up
    ok = np.isfinite(t) & np.isfinite(v)
    if not np.any(ok):
        raise InputError(trial.path, f"{what} channel {key}:{ch}", "has no finite sample")
    if kind == "depth" and float(np.mean(v[ok])) < -0.5:
        raise InputError(trial.path, f"{what} channel {key}:{ch}",
                         f"reads {float(np.mean(v[ok])):.2f} m on average: expected a depth, "
                         "positive down")
    return ChannelRecord(t[ok], v[ok], str(kind), f"{key}:{ch}", unit)


def _pressure_channel(trial: Trial, source: str) -> str | None:
    """The one pressure channel of the towed body's own recorder (``source``), if exactly one."""
    found = []
    for k in trial.streams:
        if not k.startswith(source + "/") and k != source:
            continue
        for c, u in trial.units(k).items():
            if c in PRESSURE_COLUMNS and _kind_of(u) == "pressure":
                found.append(f"{k}:{c}")
    return found[0] if len(found) == 1 else None

@dataclass
class GliderRecord:
    """What the glider measured, on the glider's clock.

    Attributes
    ----------
    t_acc, a_up
        Vertical acceleration [s], [m/s², up, gravity removed].
    t_speed, speed
        Speed over ground [s], [m/s].
    t_depth, heave
        Tow-point heave from a depth record [s], [m, up] (``None`` without one).
    a_along
        Horizontal acceleration of the tow point along its heading [m/s², forward], at ``t_acc``
        (``None`` when the IMU gives no forward axis).
    t_velocity, velocity
        The tow point's own along-track velocity record [s], [m/s] (a RUN's; ``None`` for a sea
        trial, whose speed over ground is the float's GPS, not the submerged glider's).
    tow_depth
        The tow point's depth [m, positive down] at ``t_depth`` where a channel logs it (a RUN's
        tow point, a depth record); ``None`` otherwise.
    t_gps, gps_north, gps_east
        The GPS's horizontal velocity [s], [m/s north], [m/s east] (``GLOBAL_POSITION_INT``
        ``vx``/``vy``; ``None`` without it): signed, so its mean along the track is the mean
        speed and its slow part the slow part of the surge, which a speed magnitude cannot give.
    streams
        The stream keys used, for the report.
    time_base
        ``"utc"`` or ``"source"``.
    clock
        The recorder (source name) whose clock the times are on.
    """

    t_acc: FloatArray
    a_up: FloatArray
    t_speed: FloatArray
    speed: FloatArray
    t_depth: FloatArray | None = None
    heave: FloatArray | None = None
    a_along: FloatArray | None = None
    t_velocity: FloatArray | None = None
    velocity: FloatArray | None = None
    tow_depth: FloatArray | None = None
    t_gps: FloatArray | None = None
    gps_north: FloatArray | None = None
    gps_east: FloatArray | None = None
    streams: dict[str, str] = field(default_factory=dict)
    time_base: str = "source"
    clock: str = ""

    @property
    def origin(self) -> float:
        """The glider's first sample [s] (acceleration or speed): segment times count from it."""
        return float(min(self.t_acc[0], self.t_speed[0]))

    def span(self, text: str, *, param: str = "segment") -> tuple[float, float]:
        """A ``"T0:T1"`` segment as absolute times on the glider's clock.

        Parameters
        ----------
        text
            Seconds from :attr:`origin` (``"600:660"``), or ISO-8601 (``T0/T1``) when the glider's
            time base is UTC (see :func:`trialkit.spans.parse_span`).
        param
            The parameter the text came from, named in the error.

        Returns
        -------
        tuple of float
            ``(t0, t1)`` [s] on the glider's clock.
        """
        try:
            return parse_span(text, self.origin, utc=self.time_base == "utc")
        except InputError as e:
            raise InputError(None, f"`{param}` {text!r}", e.expected) from None


@dataclass
class BodyRecord:
    """What the towed body measured, on its own clock.

    Attributes
    ----------
    t_pitch, pitch
        Pitch [s], [rad].
    t_acc, a_up
        Vertical acceleration [s], [m/s², up, gravity removed].
    streams
        The stream keys used, for the report.
    time_base
        ``"utc"`` or ``"source"``.
    clock
        The recorder (source name) whose clock the times are on.
    depth, lead_depth, tension
        The towed body's pressure or depth, the lead fish's, and the tow tension, where logged
        (``None`` otherwise); on the same clock as the IMU.
    rate
        Pitch rate [rad/s] from the IMU's gyro at ``t_acc`` (body y axis, nose up positive), or
        ``None`` when the IMU has no gyro (or only zeros).
    """

    t_pitch: FloatArray
    pitch: FloatArray
    t_acc: FloatArray
    a_up: FloatArray
    streams: dict[str, str] = field(default_factory=dict)
    time_base: str = "source"
    clock: str = ""
    depth: ChannelRecord | None = None
    lead_depth: ChannelRecord | None = None
    tension: ChannelRecord | None = None
    rate: FloatArray | None = None


_GLIDER_IMU = ("RAW_IMU", "SCALED_IMU", "SCALED_IMU2", "SCALED_IMU3", "HIGHRES_IMU")
_MAPPING_HELP = ("map them with `glider`=SOURCE (the glider's MAVLink source name, e.g. 'glider') "
                 "and `imu`=STREAM (the towed-body IMU stream, e.g. 'towed/towed/imu')")


def _si(trial: Trial, key: str, col: str) -> FloatArray:
    df = trial.stream(key, [col])
    unit = trial.units(key).get(col, "")
    try:
        v, _ = to_si(df[col].to_numpy(), unit)
    except KeyError:
        raise InputError(trial.path, f"{key}:{col}", f"unknown unit {unit!r}") from None
    return v


def _t(trial: Trial, key: str) -> FloatArray:
    return np.asarray(trial.stream(key, [])["t"].to_numpy(), dtype=np.float64)


def _clock_of(trial: Trial, key: str) -> str:
    for s in trial.manifest.get("sources", []):
        if key in s.get("streams", []):
            return str(s.get("name", key.split("/")[0]))
    return key.split("/")[0]


def is_run(trial: Trial) -> bool:
    """True for a simulator RUN (it has the ``sim/tow_point`` and ``sim/imu`` streams).

    Parameters
    ----------
    trial
        A sea trial or a simulator RUN.
    """
    return "sim/tow_point" in trial.streams and "sim/imu" in trial.streams


def glider_record(
    trial: Trial, glider: str | None = None, *, depth: str | None = None
) -> GliderRecord:
    """Read the glider's vertical acceleration, speed and (if any) depth from a trial.

    Parameters
    ----------
    trial
        A sea trial or a simulator RUN.
    glider
        The glider's source name (``glider``: its MAVLink streams ``glider/RAW_IMU`` ...) or one
        IMU stream key. Default: ``sim/tow_point`` for a RUN, else the one source with a MAVLink
        IMU message and ``VFR_HUD`` or ``GLOBAL_POSITION_INT``.
    depth
        ``STREAM:CHANNEL`` of a depth record [m, positive down] of the tow point, used for heave
        instead of integrating the acceleration.
    """
    streams = set(trial.streams)
    if glider is None and is_run(trial):
        key = "sim/tow_point"
        t = _t(trial, key)
        z = _si(trial, key, "z")
        speed = _si(trial, key, "speed")
        return GliderRecord(t, _si(trial, key, "az"), t, speed, t, z - np.mean(z),
                            a_along=_si(trial, key, "ax"), t_velocity=t, velocity=speed,
                            tow_depth=-z,
                            streams={"acceleration": f"{key}:az", "speed": f"{key}:speed",
                                     "heave": f"{key}:z", "surge": f"{key}:speed"},
                            time_base=trial.info(key)["time_base"], clock=_clock_of(trial, key))
    if glider is None:
        cands = sorted({k.split("/")[0] for k in streams
                        if k.split("/", 1)[-1] in _GLIDER_IMU and "/" in k
                        and any(f"{k.split('/')[0]}/{m}" in streams
                                for m in ("VFR_HUD", "GLOBAL_POSITION_INT"))})
        if len(cands) != 1:
            what = "no source has" if not cands else f"several sources have ({', '.join(cands)})"
            raise InputError(trial.path, "glider streams",
                             f"{what} a MAVLink IMU (RAW_IMU/SCALED_IMU) and VFR_HUD or "
                             f"GLOBAL_POSITION_INT; {_MAPPING_HELP}")
        glider = cands[0]
    if glider in streams and glider.split("/")[-1] not in ("VFR_HUD", "GLOBAL_POSITION_INT"):
        imu_key, src = glider, glider.rsplit("/", 1)[0]
    else:
        src = glider
        imus = [f"{src}/{m}" for m in _GLIDER_IMU if f"{src}/{m}" in streams]
        if not imus:
            raise InputError(trial.path, f"glider {src!r}",
                             f"no IMU stream ({', '.join(f'{src}/{m}' for m in _GLIDER_IMU[:2])}); "
                             f"{_MAPPING_HELP}")
        imu_key = imus[0]
    cols = trial.units(imu_key)
    names = [("xacc", "yacc", "zacc"), ("accel_x", "accel_y", "accel_z"),
             ("linear_acceleration.x", "linear_acceleration.y", "linear_acceleration.z")]
    trip = next((n for n in names if all(c in cols for c in n)), None)
    if trip is None:
        raise InputError(trial.path, f"stream {imu_key!r}",
                         "no accelerometer columns (xacc/yacc/zacc or accel_x/y/z)")
    t_acc = _t(trial, imu_key)
    fx, fy, fz = (_si(trial, imu_key, c) for c in trip)
    if trip[0].startswith("linear_acceleration"):  # ROS sensor_msgs/Imu is FLU: to FRD
        fy, fz = -fy, -fz
    att = f"{src}/ATTITUDE"
    if att in streams:
        ta = _t(trial, att)
        pitch = np.interp(t_acc, ta, _si(trial, att, "pitch"))
        roll = np.interp(t_acc, ta, _si(trial, att, "roll"))
    else:
        pitch = roll = np.zeros_like(t_acc)
    a_up = vertical_acceleration(fx, fz, pitch, accel_y=fy, roll=roll)
    a_along = along_track_acceleration(fx, fz, pitch, accel_y=fy, roll=roll)
    used = {"acceleration": f"{imu_key}:{','.join(trip)}",
            "surge": f"{imu_key}:{trip[0]} (integrated, about the mean speed over ground)"}
    if f"{src}/VFR_HUD" in streams:
        sk = f"{src}/VFR_HUD"
        t_sp, sp = _t(trial, sk), _si(trial, sk, "groundspeed")
        used["speed"] = f"{sk}:groundspeed"
    elif f"{src}/GLOBAL_POSITION_INT" in streams:
        sk = f"{src}/GLOBAL_POSITION_INT"
        t_sp = _t(trial, sk)
        sp = np.hypot(_si(trial, sk, "vx"), _si(trial, sk, "vy"))
        used["speed"] = f"{sk}:vx,vy"
    else:
        raise InputError(trial.path, f"glider {src!r}",
                         f"no speed telemetry ({src}/VFR_HUD or {src}/GLOBAL_POSITION_INT); "
                         f"{_MAPPING_HELP}")
    rec = GliderRecord(t_acc, a_up, t_sp, sp, a_along=a_along, streams=used,
                       time_base=trial.info(imu_key)["time_base"], clock=_clock_of(trial, imu_key))
    gpi = f"{src}/GLOBAL_POSITION_INT"
    if gpi in streams and {"vx", "vy"} <= set(trial.units(gpi)):
        rec.t_gps = _t(trial, gpi)
        rec.gps_north, rec.gps_east = _si(trial, gpi, "vx"), _si(trial, gpi, "vy")
        used["speed"] = f"{gpi}:vx,vy (along the segment's mean track)"
        used["surge"] = (f"{imu_key}:{trip[0]} integrated above {DEFAULT_HIGHPASS_HZ:g} Hz, "
                         f"{gpi}:vx,vy along the track below")
    if depth is not None:
        td, _, _ = trial.channel(depth)
        dk, dc = split_address(depth)
        dv = _si(trial, dk, dc)
        rec.t_depth, rec.heave = np.asarray(td, dtype=np.float64), -(dv - np.nanmean(dv))
        rec.tow_depth = np.asarray(dv, dtype=np.float64)
        used["heave"] = f"{depth} (depth, positive down)"
    return rec


def body_record(trial: Trial, imu: str | None = None, *, pitch: str | None = None,
                body_depth: str | None = None, lead_depth: str | None = None,
                tension: str | None = None) -> BodyRecord:
    """Read the towed body's pitch, vertical acceleration and slow channels from a trial.

    Parameters
    ----------
    trial
        A sea trial or a simulator RUN.
    imu
        The towed-body IMU stream (specific force [m/s² or g]; body frame FRD, or FLU for ROS
        ``sensor_msgs/Imu`` columns ``linear_acceleration.*``, as ``trialkit attitude``). Default:
        ``sim/imu`` for a RUN, else the one stream with ``linear_acceleration.x/y/z`` (ROS
        ``sensor_msgs/Imu``) or ``accel_x/y/z`` outside the glider's MAVLink source.
    pitch
        ``STREAM:CHANNEL`` of pitch [rad or deg]. Default: ``attitude:pitch`` (from
        ``trialkit attitude``) when present, else a RUN's ``sim/towed_body:pitch``.
    body_depth
        ``STREAM:CHANNEL`` of the towed body's depth: a pressure (absolute, Pa/hPa/mbar/bar; turned
        into depth by calibration with a stated density and atmospheric reference) or a depth [m,
        positive down]. Default: a RUN's ``sim/towed_body:z``; for a sea trial the one pressure
        channel (:data:`PRESSURE_COLUMNS`) of the towed-body IMU's own recorder, if there is
        exactly one; ``"none"``: do not use one.
    lead_depth
        ``STREAM:CHANNEL`` of the lead fish's pressure or depth (default: a RUN's
        ``sim/lead_fish:z``; ``"none"``: do not use it).
    tension
        ``STREAM:CHANNEL`` of the tow tension [N] (default: a RUN's ``sim/tension:tow_tension``;
        ``"none"``: do not use it).

    Raises
    ------
    InputError
        Missing streams (with the mapping parameters to name them), a slow channel without a unit
        or of the wrong quantity (:func:`channel_record`).
    """
    streams = trial.streams
    if imu is None:
        if is_run(trial):
            imu = "sim/imu"
        else:
            cands = [k for k in streams
                     if {"linear_acceleration.x", "linear_acceleration.z"} <= set(trial.units(k))
                     or {"accel_x", "accel_z"} <= set(trial.units(k))]
            if len(cands) != 1:
                what = ("no stream has" if not cands
                        else f"several streams have ({', '.join(cands)})")
                raise InputError(trial.path, "towed-body IMU",
                                 f"{what} linear_acceleration.x/z or accel_x/z; {_MAPPING_HELP}")
            imu = cands[0]
    try:
        imu = trial.resolve(imu)
    except InputError as e:
        raise InputError(trial.path, f"towed-body IMU {imu!r}", f"{e.expected}; {_MAPPING_HELP}") from None
    cols = trial.units(imu)
    trip = next((n for n in (("accel_x", "accel_y", "accel_z"),
                             ("linear_acceleration.x", "linear_acceleration.y",
                              "linear_acceleration.z"), ("xacc", "yacc", "zacc"))
                 if all(c in cols for c in n)), None)
    if trip is None:
        raise InputError(trial.path, f"stream {imu!r}", "no accelerometer columns "
                         "(accel_x/y/z or linear_acceleration.x/y/z)")
    t_acc = _t(trial, imu)
    fx, fy, fz = (_si(trial, imu, c) for c in trip)
    if trip[0].startswith("linear_acceleration"):  # ROS sensor_msgs/Imu is FLU: to FRD
        fy, fz = -fy, -fz
    if pitch is None:
        if "attitude" in trial.derived:
            pitch = "attitude:pitch"
        elif is_run(trial) and "sim/towed_body" in streams:
            pitch = "sim/towed_body:pitch"
        else:
            raise InputError(trial.path, "towed-body pitch",
                             "no derived attitude; run `trialkit attitude "
                             f"{trial.path} --imu {imu}` first, or pass `pitch`=STREAM:CHANNEL")
    pk, pc = split_address(pitch)
    tp = _t(trial, pk)
    pv = _si(trial, pk, pc)
    roll = np.zeros_like(t_acc)
    if pk == "attitude" and "roll" in trial.units("attitude"):
        roll = np.interp(t_acc, tp, _si(trial, "attitude", "roll"))
    a_up = vertical_acceleration(fx, fz, np.interp(t_acc, tp, pv), accel_y=fy, roll=roll)
    rec = BodyRecord(tp, pv, t_acc, a_up, {"imu": f"{imu}:{','.join(trip)}", "pitch": pitch},
                     trial.info(imu)["time_base"], _clock_of(trial, imu))
    gyro = next((n for n in ("gyro_y", "angular_velocity.y", "ygyro") if n in cols), None)
    if gyro is not None:
        wy = _si(trial, imu, gyro)
        if gyro.startswith("angular_velocity"):  # ROS FLU: about the left axis, nose down
            wy = -wy
        if np.any(wy != 0) and np.all(np.isfinite(wy)):
            rec.rate = wy
            rec.streams["pitch_rate"] = f"{imu}:{gyro}"
    run = is_run(trial)
    src = imu.split("/")[0]
    defaults = {
        "body_depth": ("sim/towed_body:z" if run and "sim/towed_body" in streams
                       else None if run else _pressure_channel(trial, src)),
        "lead_depth": "sim/lead_fish:z" if run and "sim/lead_fish" in streams else None,
        "tension": "sim/tension:tow_tension" if run and "sim/tension" in streams else None,
    }
    given = {"body_depth": body_depth, "lead_depth": lead_depth, "tension": tension}
    for name, what, expect in (("body_depth", "towed-body depth", ("pressure", "depth")),
                               ("lead_depth", "lead-fish depth", ("pressure", "depth")),
                               ("tension", "tow tension", ("force",))):
        addr = given[name]
        if addr is not None and addr.lower() == "none":
            continue
        explicit = addr is not None
        addr = addr if explicit else defaults[name]
        if addr is None:
            continue
        if not explicit:
            try:
                k, c = split_address(addr)
                if c not in trial.units(trial.resolve(k)):
                    continue
            except (InputError, KeyError):
                continue
        ch = channel_record(trial, addr, what=what, expect=expect, param=name)
        setattr(rec, {"body_depth": "depth"}.get(name, name), ch)
        rec.streams[name] = ch.address
    return rec




__all__ = ["PRESSURE_COLUMNS", "BodyRecord", "ChannelRecord", "GliderRecord", "body_record",
           "channel_record", "glider_record", "is_run"]
