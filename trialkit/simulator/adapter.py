"""The one door to the bundled simulator :mod:`towsim`: nothing else in trialkit imports it.

What passes through here:

- **Configurations** with typed ``{key: value}`` overrides (:func:`load_config`), or the
  ``"section.key=value"`` strings a user types (:func:`parse_overrides` reads them once into the
  typed form); the configuration keys trialkit reads or sets by name are the constants below.
- **Runs**: :func:`steady`, :func:`modes`, :func:`simulate` (optionally driven by a measured
  tow-point motion, :func:`tow_motion` / :func:`tow_motion_from_trial`) and :func:`write_run`
  (its folder claimed first, before the run, with :func:`claim_run`).
- **What a run means**: :func:`excitation_frequency` and :func:`run_metrics`, the summary figures
  ``trialkit sim`` prints and a sweep tabulates, computed with trialkit's own analysis functions
  (the same ones applied to sea data).
- **Errors**: every :class:`towsim.ConfigError` (a bad key, a run that blows up, a RUN folder that
  exists) becomes :class:`trialkit.errors.ConfigError`, one line, in :func:`translated`.

``towsim`` is imported when first used, so importing trialkit's analysis side stays quick.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ..errors import ConfigError, InputError
from ..outputs import Target, claim
from ..spans import parse_span, split_address

if TYPE_CHECKING:
    from typing import TypeAlias

    import towsim

    from ..store import Trial

    Config: TypeAlias = towsim.Config
    """A loaded simulator configuration (``towsim.Config``)."""
    SimResult: TypeAlias = towsim.SimResult
    """A run (``towsim.SimResult``): streams, summary, configuration."""

FloatArray = npt.NDArray[np.float64]

Overrides = Mapping[str, Any] | Sequence[str]
"""Configuration overrides: ``{"tow.speed": 1.0}`` (typed, what library code passes) or
``["tow.speed=1.0"]`` (as typed on the command line; values parsed as TOML, bare words strings)."""

# -------------------------------------------------------------------------------------------------
# Configuration keys trialkit reads or sets by name (units as in the towsim schema)
# -------------------------------------------------------------------------------------------------
TOW_SPEED = "tow.speed"
"""Tow speed through the water [m/s]."""
TOW_DEPTH = "tow.depth"
"""Mean depth of the tow point [m, positive down] in prescribed mode."""
TOW_MODE = "tow.mode"
"""``"heave"`` (prescribed tow-point heave) or ``"glider"`` (the whole wave-glider system)."""
TOW_RAMP_TIME = "tow.ramp_time"
"""Time [s] over which the tow-point heave is ramped in."""
TOW_HEAVE_SPECTRUM = "tow.heave_spectrum"
"""Prescribed heave: ``"regular"`` (a sine of ``tow.heave_period``) or ``"jonswap"`` (peak ``tow.tp``)."""
TOW_HEAVE_PERIOD = "tow.heave_period"
"""Period [s] of the regular tow-point heave."""
TOW_TP = "tow.tp"
"""Peak period [s] of the JONSWAP tow-point heave."""
SEA_SPECTRUM = "sea.spectrum"
"""Glider mode's sea: ``"regular"``, ``"jonswap"`` or a measured record."""
SEA_PERIOD = "sea.period"
"""Period [s] of glider mode's regular sea."""
SEA_TP = "sea.tp"
"""Peak period [s] of glider mode's JONSWAP sea."""
RUN_DURATION = "run.duration"
"""Simulated time [s]."""
RUN_ANALYSIS_START = "run.analysis_start"
"""Start [s] of the window the summary figures are computed over."""
RUN_OUTPUT_RATE = "run.output_rate"
"""Rate [Hz] of the recorded streams."""
GRAVITY = "environment.gravity"
"""Gravitational acceleration [m/s²]."""

NOISE_FREE_IMU: Mapping[str, float] = {
    "imu.accel_noise": 0.0,
    "imu.gyro_noise": 0.0,
    "imu.accel_bias": 0.0,
    "imu.gyro_bias": 0.0,
}
"""Overrides for an IMU without noise or bias (calibration adds the measured noise floor itself)."""

ATTENUATION_SEGMENT_S = 20.0
"""Welch segment [s] of the summary attenuation (0.05 Hz bins in the paper's 100–140 s window)."""


# -------------------------------------------------------------------------------------------------
# Errors and configurations
# -------------------------------------------------------------------------------------------------
@contextmanager
def translated() -> Iterator[None]:
    """Turn a :class:`towsim.ConfigError` raised inside the block into trialkit's :class:`ConfigError`.

    The message (one line naming the key, its unit and range, or the run that failed) is kept.
    """
    import towsim

    try:
        yield
    except towsim.ConfigError as e:
        raise ConfigError(str(e)) from None


def parse_value(text: str) -> Any:
    """A configuration value as typed on the command line, read as :func:`parse_overrides` does.

    Parameters
    ----------
    text
        TOML (``1.5`` a float, ``8`` an integer, ``true`` a boolean, ``"a b"`` a string), else a
        bare word (a string).
    """
    from towsim.config import _parse_override

    return _parse_override(f"value.value={text}")[1]


def parse_overrides(texts: Sequence[str]) -> dict[str, Any]:
    """Read ``"section.key=value"`` strings into typed ``{key: value}`` overrides.

    Parameters
    ----------
    texts
        Overrides as typed on the command line (``--set tow.speed=1.5``); each value is parsed as
        TOML (``1.5`` a float, ``8`` an integer, ``true`` a boolean), a bare word is a string.

    Returns
    -------
    dict
        Key → value, in the order given (a key given twice keeps its last value).

    Raises
    ------
    ConfigError
        A text that is not ``section.key=value``.
    """
    from towsim.config import _parse_override

    out: dict[str, Any] = {}
    with translated():
        for text in texts:
            key, value = _parse_override(text)
            out.pop(key, None)
            out[key] = value
    return out


def load_config(source: Any, overrides: Overrides = (), *, name: str | None = None) -> towsim.Config:
    """Load and validate a simulator configuration.

    Parameters
    ----------
    source
        A bundled name (``"baseline"``), a TOML file path, a RUN folder (its recorded
        configuration), a nested mapping, or a ``towsim.Config``.
    overrides
        Applied after ``source``, validated like the file (see :data:`Overrides`).
    name
        The configuration's name (default: the bundled name or the file stem).

    Returns
    -------
    towsim.Config
        Every key present; ``config["tow.speed"]`` reads one effective value (SI units).

    Raises
    ------
    ConfigError
        Unknown key, wrong type or out-of-range value (one line: key, unit, range).
    """
    import towsim

    with translated():
        return towsim.load_config(source, overrides, name=name)


def config_units() -> dict[str, str]:
    """The unit of every configuration key, from the simulator's schema (``towsim.config.SCHEMA``).

    Returns
    -------
    dict of str to str
        ``"section.key"`` → its SI unit (``"m/s"``; ``"-"`` dimensionless, ``""`` a word or a path),
        for tables and labels outside the simulator layer (the report's run configuration).
    """
    from towsim.config import SCHEMA

    return {k: f.unit for k, f in SCHEMA.items()}


def dump_config(config: towsim.Config) -> str:
    """The effective configuration as TOML text, which :func:`load_config` reads back identically.

    Parameters
    ----------
    config
        A loaded configuration.
    """
    import towsim

    return towsim.dump_config(config)


def output_rate(config: towsim.Config) -> float:
    """The rate [Hz] of a run's recorded streams (``run.output_rate``).

    Parameters
    ----------
    config
        A loaded configuration.
    """
    return float(config[RUN_OUTPUT_RATE])


def analysis_start(config: towsim.Config) -> float:
    """The start [s] of the window a run's summary figures cover (``run.analysis_start``).

    Parameters
    ----------
    config
        A loaded configuration.
    """
    return float(config[RUN_ANALYSIS_START])


def config_tree(config: Any) -> dict[str, dict[str, Any]]:
    """The configuration as a nested dict that keeps its inheritances.

    Unlike ``config.to_dict()`` (every key resolved), a key that copies another (the wave section's
    cable properties copy the vertical cable's unless set) stays ``"inherit"``, so that loading
    the tree with an override of the vertical cable's key changes both, as ``--set`` on the
    original file would.

    Parameters
    ----------
    config
        A ``towsim.Config`` (its own inheritances are kept; :func:`load_config` of a Config
        would resolve them), or anything :func:`load_config` reads.

    Returns
    -------
    dict
        Section → key → value (the key's unit) or ``"inherit"``; :func:`load_config` reads it.
    """
    import towsim

    cfg = config if isinstance(config, towsim.Config) else load_config(config)
    out: dict[str, dict[str, Any]] = {}
    for k, v in cfg.values.items():
        sec, _, name = k.partition(".")
        out.setdefault(sec, {})[name] = v
    return out


def key_range(key: str) -> tuple[float | None, float | None, bool, str]:
    """The valid range of a numeric configuration key, as the towsim schema states it.

    Parameters
    ----------
    key
        A configuration key (``"vertical_cable.normal_drag"``).

    Returns
    -------
    tuple
        ``(lo, hi, lo_open, unit)``: the closed range in the key's SI unit (``None``: no limit on
        that side), whether ``lo`` itself is excluded, and the unit (``"-"`` dimensionless).

    Raises
    ------
    ConfigError
        Not a configuration key, or not a number.
    """
    from towsim.config import SCHEMA

    fld = SCHEMA.get(key)
    if fld is None:
        load_config("baseline", {key: 0})  # raises the schema's own one-line message
        raise ConfigError(f"{key}: not a configuration key")  # pragma: no cover
    if not fld.kind.startswith(("float", "int")):
        raise ConfigError(f"{key}: not a number, cannot be fitted")
    return fld.lo, fld.hi, bool(fld.lo_open), fld.unit


# -------------------------------------------------------------------------------------------------
# Runs
# -------------------------------------------------------------------------------------------------
def steady(config: towsim.Config) -> towsim.SteadyResult:
    """Solve the steady towed shape (terminal depth [m], layback [m], tow tension [N], the shape).

    Parameters
    ----------
    config
        A loaded configuration; ``tow.speed`` [m/s] sets the tow.
    """
    import towsim

    with translated():
        return towsim.steady(config)


def modes(config: towsim.Config, n: int) -> towsim.ModalResult:
    """The ``n`` lowest natural modes about the steady tow (frequencies [Hz], damping ratios).

    Parameters
    ----------
    config
        A loaded configuration.
    n
        Number of modes [–].
    """
    import towsim

    with translated():
        return towsim.modes(config, n)


def tow_motion(t: npt.ArrayLike, heave: npt.ArrayLike,
               speed: npt.ArrayLike | None = None) -> towsim.TowMotion:
    """A measured tow-point motion to drive a run with.

    Parameters
    ----------
    t
        Sample times [s], strictly increasing (the run starts at ``t[0]``).
    heave
        Tow-point heave [m], up positive.
    speed
        Speed through the water [m/s] at ``t``, or ``None`` to hold ``tow.speed``.

    Raises
    ------
    ConfigError
        Times not increasing, non-finite samples, lengths that differ.
    """
    import towsim

    with translated():
        return towsim.TowMotion(np.asarray(t), np.asarray(heave),
                                None if speed is None else np.asarray(speed))


def simulate(config: towsim.Config, *, motion: towsim.TowMotion | None = None,
             progress: Callable[[float], None] | None = None) -> towsim.SimResult:
    """Run the simulator from the steady state.

    Parameters
    ----------
    config
        A loaded configuration (``run.duration`` [s] of simulated time).
    motion
        A measured tow-point motion (:func:`tow_motion`) instead of the configured heave.
    progress
        Called with the fraction [0–1] of the run done.

    Raises
    ------
    ConfigError
        The run blew up (the message says which parameter to change).
    """
    import towsim

    with translated():
        return towsim.simulate(config, tow_motion=motion, progress=progress)


def claim_run(out: str | Path, *, overwrite: bool = False, inputs: Sequence[str | Path] = (),
              param: str = "out") -> Target:
    """Claim a RUN folder before the simulation runs (:func:`trialkit.outputs.claim`, kind ``"run"``).

    Parameters
    ----------
    out
        The RUN folder.
    overwrite
        Replace an existing RUN there (only a RUN trialkit wrote, holding nothing else).
    inputs
        The files and folders the run is made from (a configuration file, a trial it is driven
        from): the RUN may be none of them, nor hold or lie inside one.
    param
        The output parameter's name for messages (``"run_out"`` for calibrate's RUN).

    Returns
    -------
    trialkit.outputs.Target
        Pass it to :func:`write_run`.
    """
    return claim(out, kind="run", inputs=inputs, overwrite=overwrite, param=param)


def write_run(result: towsim.SimResult, out: str | Path | Target, *, overwrite: bool = False,
              inputs: Sequence[str | Path] = (), extra: Mapping[str, Any] | None = None) -> Path:
    """Write a run as a RUN trial folder, which every trialkit command reads.

    The folder is claimed like every trialkit output (:mod:`trialkit.outputs`): built aside, committed
    with a no-replace rename, replacing only a RUN trialkit wrote.

    Parameters
    ----------
    result
        What :func:`simulate` returned.
    out
        The RUN folder, or the :class:`~trialkit.outputs.Target` :func:`claim_run` returned for it
        (claimed before the run; ``overwrite`` and ``inputs`` are then its own).
    overwrite
        Replace an existing RUN at ``out``.
    inputs
        As :func:`claim_run`.
    extra
        More top-level manifest entries (``calibration``: what the RUN was fitted to), written
        before the commit.

    Returns
    -------
    pathlib.Path
        The folder written.

    Raises
    ------
    trialkit.outputs.OutputExistsError
        ``out`` exists and may not be replaced (or another writer took it first).
    """
    from towsim.run_io import write_run_into

    from ..store import MANIFEST, write_json_atomic

    target = out if isinstance(out, Target) else claim_run(out, overwrite=overwrite, inputs=inputs)
    with translated(), target.building() as tmp:
        write_run_into(result, tmp, name=target.path.name)
        if extra:
            manifest = json.loads((tmp / MANIFEST).read_text(encoding="utf-8"))
            manifest.update(extra)
            write_json_atomic(tmp / MANIFEST, manifest)
    return Path(target.shown) if target.shown else target.path


def tow_motion_from_trial(
    heave: tuple[str | Path | Trial, str],
    speed: tuple[str | Path | Trial, str] | None = None,
    window: str | tuple[float, float] | None = None,
) -> towsim.TowMotion:
    """A tow-point motion from trial channels, converted to SI through :mod:`trialkit.units`.

    Parameters
    ----------
    heave
        ``(TRIAL, STREAM:CHANNEL)`` of the tow-point heave [m, up] (any length unit).
    speed
        ``(TRIAL, STREAM:CHANNEL)`` of the tow speed [m/s] (any speed unit), interpolated onto the
        heave's times; ``None`` holds ``tow.speed``.
    window
        ``"T0:T1"`` seconds from the heave stream's first sample (ISO-8601 on a UTC trial), or
        absolute ``(t0, t1)`` [s] on its clock; ``None`` keeps the whole record.

    Raises
    ------
    ConfigError
        A channel whose unit is not a length (heave) or a speed.
    InputError
        A channel that is not ``STREAM:CHANNEL`` of the trial, a bad ``window``.
    """
    from ..store import Trial, open_trial
    from ..units import si_unit, to_si

    def read(spec: tuple[str | Path | Trial, str], want: str
             ) -> tuple[FloatArray, FloatArray, Trial, str]:
        source, address = spec
        trial = source if isinstance(source, Trial) else open_trial(source)
        t, v, unit = trial.channel(address)
        if si_unit(unit) != want:
            raise ConfigError(f"{source}: channel {address!r} is in {unit!r}; expected {want}")
        key, _ = split_address(address)
        return np.asarray(t, float), to_si(v, unit)[0], trial, key

    t, h, trial, key = read(heave, "m")
    sp = None
    if speed is not None:
        ts, vs, _, _ = read(speed, "m/s")
        sp = np.interp(t, ts, vs)
    if window is not None:
        if isinstance(window, str):
            utc = trial.info(key).get("time_base") == "utc"
            try:
                t0, t1 = parse_span(window, trial.origin(key), utc=utc)
            except InputError as e:
                raise InputError(None, f"`window` {window!r}", e.expected) from None
        else:
            t0, t1 = window
        sel = (t >= t0) & (t <= t1)
        t, h = t[sel], h[sel]
        sp = None if sp is None else sp[sel]
    return tow_motion(t, h, sp)


# -------------------------------------------------------------------------------------------------
# What a run means
# -------------------------------------------------------------------------------------------------
def excitation_frequency(result: towsim.SimResult) -> float:
    """The tow-point excitation frequency [Hz] of a run.

    The heave period or JONSWAP peak of a prescribed heave, the sea period or peak in glider mode;
    for a measured tow motion (or a measured sea), the dominant frequency of the tow-point heave
    acceleration.

    Parameters
    ----------
    result
        What :func:`simulate` returned (``config``, ``streams``, ``extra``).
    """
    from .. import spectral

    cfg = result.config
    measured_sea = cfg[TOW_MODE] == "glider" and cfg[SEA_SPECTRUM] not in ("regular", "jonswap")
    if cfg[TOW_MODE] == "glider" and not measured_sea:
        return 1.0 / (cfg[SEA_TP] if cfg[SEA_SPECTRUM] == "jonswap" else cfg[SEA_PERIOD])
    if result.extra.get("tow_motion") or measured_sea:
        cols = result.streams["tow_point"][0]
        fs = output_rate(cfg)
        p = spectral.welch_psd(
            cols["az"], fs, segment_s=min(ATTENUATION_SEGMENT_S, len(cols["az"]) / fs)
        )
        f, _ = spectral.dominant_frequency(p.f, p.pxx)
        return float(f)
    if cfg[TOW_HEAVE_SPECTRUM] == "jonswap":
        return 1.0 / cfg[TOW_TP]
    return 1.0 / cfg[TOW_HEAVE_PERIOD]


def analysis_window(t: FloatArray, t0: float) -> npt.NDArray[np.bool_]:
    """The samples at or after ``t0`` [s] (all of them when fewer than 8 are).

    Parameters
    ----------
    t
        Sample times [s].
    t0
        Start of the analysis window [s].
    """
    sel = t >= t0
    if np.count_nonzero(sel) < 8:
        sel = np.ones_like(t, dtype=bool)
    return np.asarray(sel, dtype=bool)


def run_metrics(result: towsim.SimResult) -> dict[str, Any]:
    """The summary figures of a run over its analysis window (``run.analysis_start`` on).

    The Eq. 9 attenuation of vertical acceleration from the tow point to the towed body at the
    excitation frequency (:func:`trialkit.spectral.attenuation_db`), the towed body's pitch mean
    and average true range (:func:`trialkit.stats.atr`, windows of one excitation period) and heave
    standard deviation; in glider mode also paper Table 7 (speed and pitch mean and ATR of the
    float, the glider and the towed body).

    Parameters
    ----------
    result
        What :func:`simulate` returned (``config``, ``streams``, ``extra``).

    Returns
    -------
    dict
        ``attenuation_db`` [dB], ``excitation_frequency_hz`` [Hz], ``atr_window_s`` [s],
        ``body_pitch_mean_deg`` [deg], ``body_pitch_atr_deg`` [deg], ``body_heave_std_m`` [m]
        (and ``table7``: speeds [m/s], pitch [deg]).
    """
    from .. import spectral, stats

    cfg = result.config
    fs = output_rate(cfg)
    t0 = analysis_start(cfg)
    tp = result.streams["tow_point"][0]
    tb = result.streams["towed_body"][0]
    sel = analysis_window(tb["t"], t0)
    f0 = excitation_frequency(result)
    n = int(np.count_nonzero(sel))
    seg = min(ATTENUATION_SEGMENT_S, n / fs)
    heave = float(np.std(tp["z"][sel]))
    if heave > 0 and math.isfinite(f0) and f0 > 0:
        att = spectral.attenuation_db(tp["az"][sel], tb["az"][sel], fs, f0, segment_s=seg)
    else:
        att = math.nan
    pitch = np.degrees(tb["pitch"][sel])
    # ATR over windows of one excitation (wave) period, as Table 7 reads it; the signal's own dominant
    # period when no excitation frequency is known.
    atr_window = 1.0 / f0 if math.isfinite(f0) and f0 > 0 else None
    out: dict[str, Any] = {
        "attenuation_db": att,
        "excitation_frequency_hz": f0,
        "atr_window_s": atr_window,
        "body_pitch_mean_deg": float(np.mean(pitch)),
        "body_pitch_atr_deg": stats.atr(pitch, fs, window_s=atr_window),
        "body_heave_std_m": float(np.std(tb["z"][sel])),
    }
    if "float" in result.streams and "glider" in result.streams:
        table7: dict[str, Any] = {}
        for name in ("float", "glider", "towed_body"):
            cols = result.streams[name][0]
            s = analysis_window(cols["t"], t0)
            rate = 1.0 / float(np.median(np.diff(cols["t"])))
            sp = cols["speed"][s]
            pd = np.degrees(cols["pitch"][s])
            table7[name] = {
                "speed_mean": float(np.mean(sp)),
                "speed_atr": stats.atr(sp, rate, window_s=atr_window),
                "pitch_mean_deg": float(np.mean(pd)),
                "pitch_atr_deg": stats.atr(pd, rate, window_s=atr_window),
            }
        out["table7"] = table7
    return out


__all__ = [
    "ATTENUATION_SEGMENT_S",
    "GRAVITY",
    "NOISE_FREE_IMU",
    "RUN_ANALYSIS_START",
    "RUN_DURATION",
    "RUN_OUTPUT_RATE",
    "TOW_RAMP_TIME",
    "TOW_SPEED",
    "Overrides",
    "analysis_start",
    "analysis_window",
    "claim_run",
    "config_tree",
    "config_units",
    "dump_config",
    "excitation_frequency",
    "key_range",
    "load_config",
    "modes",
    "output_rate",
    "parse_overrides",
    "parse_value",
    "run_metrics",
    "simulate",
    "steady",
    "tow_motion",
    "tow_motion_from_trial",
    "translated",
    "write_run",
]
