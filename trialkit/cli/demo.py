"""``trialkit demo``: the whole pipeline on the bundled sample trial, step by step.

ingest → attitude → segments → steady state and dynamic simulation → calibrate → compare → report.
Each step is the very command a user would type (run in-process, so the demo exercises the real CLI);
the demo prints each command, its headline numbers, and at the end the path of ``report.html``.

The sample trial (``datasets/sample``, synthetic, see its README) has three stretches of different sea
state, I–III, of 600 s each; the demo analyses them as the paper's Segments I–III (Table 8).
"""

from __future__ import annotations

import contextlib
import io
import json
import shlex
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import click

from ..errors import InputError

SAMPLE_FILES = ("glider.tlog", "towed_body.mcap", "sea_state.csv")
SEGMENTS = ("I=60:590", "II=660:1190", "III=1260:1790")
"""The sample's three sea-state stretches, trimmed by a minute at each change [s from the start]."""
CALIBRATION_SEGMENT = "700:820"
VALIDATION_SEGMENTS = ("300:420", "1500:1620")
CALIBRATION_PARAMS = "vertical_cable.normal_drag,towed_body.moment_rate"
TRANSFER = ("--input", "glider/SCALED_IMU2:zacc", "--output", "towed_body/towed/imu:linear_acceleration.z")
"""Vertical acceleration at the tow point (the glider's IMU) → at the towed body (its IMU)."""


def sample_dir() -> Path:
    """The bundled sample trial's folder (``datasets/sample`` of the source tree)."""
    here = Path(__file__).resolve().parents[2] / "datasets" / "sample"
    if not all((here / f).is_file() for f in SAMPLE_FILES):
        raise InputError(here, None, "the bundled sample trial is missing; run "
                         "`python datasets/make_sample.py` to regenerate it")
    return here


def _run(args: Sequence[str], *, capture_json: bool, log: Callable[[str], None]) -> Any:
    """Run one ``trialkit`` command in-process; return its JSON document when ``capture_json``."""
    from . import main

    log("$ trialkit " + " ".join(shlex.quote(a) for a in args))
    buf = io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(buf):
        try:
            main.main(list(args), prog_name="trialkit", standalone_mode=False)
        except SystemExit as e:  # friendly() exits 1 after printing the reason on stderr
            if e.code:
                raise click.ClickException(f"step failed: trialkit {' '.join(args)}") from None
    log(f"  ({time.perf_counter() - t0:.1f} s)")
    out = buf.getvalue()
    if capture_json:
        return json.loads(out)
    return out


def run_demo(out: str | Path = "demo-out", *, log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the whole pipeline on the bundled sample into ``out``, each step a ``trialkit`` command.

    Parameters
    ----------
    out : str or Path
        Folder for the trial, the runs, the fitted configuration, the comparison and ``report.html``
        (created; its earlier contents of the same names are replaced).
    log : callable, optional
        Receives each progress line (default: stderr).

    Returns
    -------
    dict
        The headline figures: ``ledger``, ``attitude``, ``segments`` (SI: radians, rad², Hz, dB),
        ``steady`` (m, N), ``sim``, ``calibration``, ``compare``, ``report`` (its path) and
        ``wall_time_s`` [s].

    Raises
    ------
    InputError
        The bundled sample is missing.
    click.ClickException
        A step failed (its own message is already on stderr).
    """
    say = log or (lambda s: click.echo(s, err=True))
    outp = Path(out)
    outp.mkdir(parents=True, exist_ok=True)
    src = sample_dir()
    trial = str(outp / "trial")
    run = str(outp / "run")
    fitted = str(outp / "fitted.toml")
    t_start = time.perf_counter()
    head: dict[str, Any] = {}

    say("[1/8] ingest the glider's tlog, the towed body's MCAP and the sea-state CSV")
    ing = _run(["ingest", *[str(src / f) for f in SAMPLE_FILES], "--out", trial, "--overwrite",
                "--json"], capture_json=True, log=say)
    head["ledger"] = {k: v["totals"] for k, v in ing["ledger"].items()}
    for k, v in head["ledger"].items():
        say(f"  {k}: {v['seen']} frames seen, {v['kept']} kept, dropped {v['dropped'] or 'none'}")

    say("[2/8] towed-body pitch and roll: Kalman filter + RTS smoother on the raw IMU")
    att = _run(["attitude", trial, "--imu", "towed_body/towed/imu", "--smooth", "--json"],
               capture_json=True, log=say)
    head["attitude"] = {k: att.get(k) for k in ("samples", "pitch_mean_deg", "pitch_std_deg")
                        if k in att}

    say("[3/8] segment statistics (paper Table 8) and glider -> towed body transmissibility")
    seg_args = ["segments", trial, *TRANSFER]
    for s in SEGMENTS:
        seg_args += ["--segment", s]
    table = _run([*seg_args, "--markdown"], capture_json=False, log=say)
    say(table.rstrip())
    segj = _run([*seg_args, "--json"], capture_json=True, log=say)
    head["segments"] = []
    for s in segj["segments"]:
        row = {"name": s["name"], **{k: s["channels"].get("attitude:pitch", {}).get(k)
                                     for k in ("dominant_frequency_hz", "mean", "variance")}}
        first = ((s.get("transfer") or {}).get("attenuation") or [{}])[0]
        row["attenuation_db"] = first.get("attenuation_db")
        row["attenuation_is_lower_bound"] = first.get("attenuation_is_lower_bound")
        head["segments"].append(row)

    say("[4/8] simulator: steady state of the baseline tow at the trial's speed")
    st = _run(["sim", "baseline", "--steady", "--set", "tow.speed=0.25", "--json"],
              capture_json=True, log=say)
    head["steady"] = {k: st.get(k) for k in ("terminal_depth_m", "layback_m", "tow_drag_n",
                                              "tow_tension_n")}
    say(f"  terminal depth {st['terminal_depth_m']:.2f} m, layback {st['layback_m']:.2f} m, "
        f"tow drag {st['tow_drag_n']:.1f} N (the horizontal pull the glider must deliver; "
        f"tension {st['tow_tension_n']:.1f} N, mostly the hanging weight)")

    say("[5/8] simulator: dynamic run, 1 m / 4 s heave at the tow point")
    dyn = _run(["sim", "baseline", "--out", run, "--overwrite", "--set", "tow.speed=0.25",
                "--set", "tow.heave_amplitude=0.5", "--set", "tow.heave_period=4", "--json"],
               capture_json=True, log=say)
    head["sim"] = {k: dyn.get(k) for k in ("attenuation_db", "body_pitch_atr_deg", "wall_time_s",
                                            "sim_time_s")}
    say(f"  attenuation {dyn.get('attenuation_db', float('nan')):.1f} dB at 0.25 Hz; "
        f"{dyn.get('sim_time_s', 0):.0f} s simulated in {dyn.get('wall_time_s', 0):.2f} s")

    say("[6/8] calibrate the simulator to segment II, judge it on I and III")
    cal_args = ["calibrate", trial, "--segment", CALIBRATION_SEGMENT, "--config", "baseline",
                "--out", fitted, "--params", CALIBRATION_PARAMS, "--overwrite", "--json"]
    for v in VALIDATION_SEGMENTS:
        cal_args += ["--validate", v]
    cal = _run(cal_args, capture_json=True, log=say)
    head["calibration"] = {k: cal.get(k) for k in ("parameters", "held", "clock_offset", "chi2",
                                                    "fit", "validation", "validation_verdict",
                                                    "converged") if k in cal}
    off = cal.get("clock_offset") or {}
    if off.get("offset_s") is not None:
        say(f"  clock offset glider - towed body: {off['offset_s']:+.3f} s "
            f"± {off.get('uncertainty_s') or float('nan'):.3f} s ({off.get('method')})")
    for line in calibration_lines(head["calibration"]):
        say(line)
    cal_run = cal.get("run") or str(Path(fitted).with_name(Path(fitted).stem + "-run"))

    say("[7/8] compare the calibrated run with the trial")
    cmp_ = _run(["compare", trial, cal_run, "--out", str(outp / "compare"), "--segment",
                 CALIBRATION_SEGMENT, "--overwrite", "--json"], capture_json=True, log=say)
    head["compare"] = {k: cmp_.get(k) for k in ("figures", "table") if k in cmp_}

    say("[8/8] report")
    report = str(outp / "report.html")
    rep_args = ["report", trial, "--run", cal_run, "--out", report, "--overwrite", "--json",
                *TRANSFER]
    for s in SEGMENTS:
        rep_args += ["--segment", s]
    _run(rep_args, capture_json=True, log=say)
    head["report"] = report
    head["wall_time_s"] = time.perf_counter() - t_start
    return head


def calibration_lines(cal: dict[str, Any]) -> list[str]:
    """What the calibration fitted, what it held and why, its χ² and the validation verdict.

    Parameters
    ----------
    cal
        The calibration's JSON document (``trialkit calibrate --json``), or the part of it the
        demo keeps.

    Returns
    -------
    list of str
        Indented lines in the parameters' own units.
    """
    out = []
    for p in cal.get("parameters") or []:
        out.append(f"  calibrated {p['name']} = {p['value']:.4g}, 95 % {p.get('interval') or '–'} "
                   f"({p.get('verdict') or p.get('method')})")
    for h in cal.get("held") or []:
        got = (f"; the fit gave {h['fitted_value']:.4g}, 95 % {h['interval']}"
               if h.get("fitted_value") is not None and h.get("interval") else "")
        out.append(f"  held {h['name']} = {h['value']:.4g} (not written as fitted): "
                   f"{h['verdict']}{got}")
    chi2 = cal.get("chi2") or {}
    if chi2.get("total") is not None:
        out.append(f"  fit: χ² = {chi2['total']:.4g} for ν = {chi2.get('dof')} "
                   f"(p = {chi2.get('p_value', float('nan')):.2g})")
    verdict = cal.get("validation_verdict") or {}
    if verdict.get("text"):
        out.append(f"  validation: {verdict['text']}")
    return out


def demo_text(head: dict[str, Any]) -> str:
    """The closing summary the demo prints on stdout.

    Parameters
    ----------
    head : dict
        What :func:`run_demo` returned.

    Returns
    -------
    str
        A few lines in display units (degrees, deg², dB, m, N).
    """
    lines = ["", "trialkit demo: done in {:.0f} s".format(head["wall_time_s"])]
    for s in head.get("segments", []):
        f = s.get("dominant_frequency_hz")
        m, v = s.get("mean"), s.get("variance")
        if f is not None and m is not None and v is not None:
            import math

            att = s.get("attenuation_db")
            meas = ""
            if att is not None:
                meas = (f", measured attenuation {'>= ' if s.get('attenuation_is_lower_bound') else ''}"
                        f"{att:.1f} dB")
            lines.append(f"  segment {s['name']}: dominant {f:.3f} Hz, mean pitch "
                         f"{math.degrees(m):.3f} deg, pitch variance {math.degrees(1) ** 2 * v:.4f} deg^2"
                         f"{meas}")
    st = head.get("steady", {})
    if st:
        lines.append(f"  steady tow at 0.25 m/s: terminal depth {st['terminal_depth_m']:.2f} m, "
                     f"tow drag {st['tow_drag_n']:.1f} N (the glider's pull)")
    sim = head.get("sim", {})
    if sim.get("attenuation_db") is not None:
        lines.append(f"  simulated attenuation tow point -> towed body: {sim['attenuation_db']:.1f} dB")
    lines += calibration_lines(head.get("calibration", {}))
    lines.append(f"  report: {head['report']}")
    return "\n".join(lines)


@click.command("demo")
@click.option("--out", default="demo-out", show_default=True, type=click.Path(),
              help="Folder for the trial, runs, figures and report.html.")
@click.option("--json", "as_json", is_flag=True, help="Print one JSON document on stdout.")
def demo_cmd(out: str, as_json: bool) -> None:
    """Run the whole pipeline on the bundled sample trial and end with the report's path.

    \b
    Example:
      trialkit demo --out demo-out
    """
    from . import emit_json

    try:
        head = run_demo(out)
    except InputError as e:
        click.echo(f"trialkit: {e}", err=True)
        sys.exit(1)
    if as_json:
        emit_json({"schema": "trialkit.demo/1", **head})
    else:
        click.echo(demo_text(head))
