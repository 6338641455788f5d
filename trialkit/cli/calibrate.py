"""``trialkit calibrate``: fit the simulator to a trial segment; FITTED.toml and the calibrated RUN.

Library errors name the parameters they concern as ```name``` (``segment``, ``max_evals``); the
command shows them as its flags (:data:`FLAGS`, through :func:`trialkit.cli.friendly`).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import click

from . import comma_list, emit_json, friendly, json_option, overwrite_option
from .progress import progress

FLAGS: dict[str, str] = {
    "segment": "--segment",
    "validate": "--validate",
    "config": "--config/--set",
    "params": "--params",
    "bounds": "--bounds",
    "weights": "--weights",
    "offset": "--offset",
    "glider": "--glider",
    "imu": "--imu",
    "pitch": "--pitch",
    "depth": "--depth",
    "body_depth": "--body-depth",
    "lead_depth": "--lead-depth",
    "tension": "--tension",
    "free_anyway": "--free-anyway",
    "max_evals": "--max-evals",
    "interval_evals": "--interval-evals",
    "scan": "--scan",
    "run_out": "--run",
    "overwrite": "--overwrite",
}
"""``trialkit calibrate``'s flags by the library parameter they set."""


def _fmt_value(v: float) -> str:
    return "inf" if not math.isfinite(v) else f"{v:.4g}"


def _head(res: Any) -> None:
    c = res.clock
    click.echo(f"clock offset: {c.offset_s:+.3f} ± {c.uncertainty_s:.3f} s ({c.method})")
    for f in res.fits or [res.fit]:
        click.echo(f"segment {f.label} s: mean speed {f.speed_mps:.3f} m/s, excited band "
                   f"{f.band.fmin:.3f}–{f.band.fmax:.3f} Hz, rows "
                   + ", ".join(f"{k} {n}" for k, n in f.rows.items() if k in f.fitted_targets))
    click.echo(res.noise_options.text())
    ident = res.identifiability
    click.echo(f"identifiability at the start ({ident.get('runs', 0)} simulator runs, before "
               "the fit; a parameter is fitted when its linearised 95 % interval is within "
               "×/÷ 2):")
    for line in res.identifiability_text.splitlines():
        click.echo("  " + line)
    if res.held:
        click.echo("held at their configured values (not written as fitted):")
        for h in res.held:
            by = h.would_identify()
            click.echo(f"  {h.name} = {h.value:.4g}: {h.verdict}; {h.reason}"
                       + ("" if by is None or by in h.reason else f"; would be identified by {by}"))


def _print_identify(res: Any) -> None:
    _head(res)
    free = res.identifiability.get("free", [])
    click.echo("would fit: " + (", ".join(free) if free else "nothing"))
    tm = res.timing
    click.echo(f"{res.evaluations} simulator runs on {res.engine}: {tm['total_s']:.1f} s")


def _print_result(res: Any) -> None:
    from ..simulator.calibrate import TARGETS

    _head(res)
    w = max([36, *(len(p.name) for p in res.parameters)])
    click.echo(f"{'parameter':{w}s} {'start':>10s} {'fitted':>10s}  {'95 % interval':28s} "
               f"{'method':9s} verdict")
    for p in res.parameters:
        note = "  (at a bound)" if p.at_bound else ""
        click.echo(f"{p.name:{w}s} {p.start:10.4g} {p.value:10.4g}  {p.interval:28s} "
                   f"{p.method:9s} {p.verdict}: {p.reason}{note}")
    if not res.parameters:
        click.echo("nothing fitted: every parameter is held")
    if res.chi2 is not None:
        click.echo(res.chi2.text())
    click.echo(f"{'misfit':22s} {'before':>10s} {'after':>10s}  unit")
    for k, (unit, _) in TARGETS.items():
        a, b = res.fit.before.get(k, math.nan), res.fit.after.get(k, math.nan)
        if not (math.isfinite(a) and math.isfinite(b)):
            continue
        used = "" if k in res.fit.fitted_targets else "  (not fitted)"
        click.echo(f"{k:22s} {a:10.3g} {b:10.3g}  {unit}{used}")
    for v in res.validation:
        per = ", ".join(f"{k} {v.chi2_after[k]:.3g} ({v.rows[k]})" for k in v.fitted_targets)
        pred = ("" if v.chi2_predictive is None else
                f", predictive χ² {v.chi2_predictive:.4g} (the fitted parameters' uncertainty "
                "counted)")
        click.echo(f"validate {v.label} s: χ² {v.chi2:.4g} for {v.n_rows} rows (start "
                   f"{sum(v.chi2_before.get(k, 0.0) for k in v.fitted_targets):.4g}){pred}; "
                   f"{per}")
    if res.verdict is not None:
        click.echo(f"validation: {res.verdict.text}")
    tm = res.timing
    click.echo(f"{res.evaluations} simulator runs on {res.engine}: {tm['total_s']:.1f} s total "
               f"(identifiability {tm.get('identify_s', 0):.1f} s, fit {tm.get('fit_s', 0):.1f} s, "
               f"intervals {tm.get('intervals_s', 0):.1f} s), {tm['simulation_s']:.1f} s waiting "
               "for simulations")
    if res.fitted_config is not None:
        click.echo(f"wrote {res.fitted_config} and the calibrated run {res.run}")


@click.command("calibrate")
@click.argument("trial", type=click.Path(exists=True, file_okay=False))
@click.option("--segment", "segments", required=True, multiple=True, metavar="T0:T1",
              help="Segment to fit, seconds from the trial's first sample (or ISO/ISO); "
                   "repeat to fit several jointly (one parameter set).")
@click.option("--config", "config", default="baseline", show_default=True, metavar="CONFIG",
              help="Starting simulator configuration (TOML path or bundled name).")
@click.option("--set", "sets", multiple=True, metavar="KEY=VALUE",
              help="Override a configuration key of the start (repeatable).")
@click.option("--out", default=None, type=click.Path(dir_okay=False), metavar="FITTED.toml",
              help="Fitted configuration to write (a complete one `trialkit sim` runs); "
                   "required unless --identify-only.")
@click.option("--run", "run_out", type=click.Path(file_okay=False), metavar="RUN",
              help="Calibrated RUN folder [default: <FITTED>-run beside --out].")
@click.option("--params", multiple=True, metavar="a.b,c.d",
              help="Configuration keys to fit, comma-separated or repeated [default: the cables' "
                   "normal drag, bending stiffness and damping, the body's pitch damping and "
                   "restoring derivatives, the items' net buoyancy]. Those the data cannot "
                   "identify are held at their configured values.")
@click.option("--free-anyway", "free_anyway", multiple=True, metavar="KEY",
              help="Fit KEY even when the identifiability analysis would hold it (repeatable).")
@click.option("--identify-only", is_flag=True,
              help="Print which parameters the chosen channels and segments identify (2n+1 "
                   "runs) and stop: nothing fitted, nothing written.")
@click.option("--bounds", multiple=True, metavar="KEY=LO:HI",
              help="Bounds of a fitted parameter (repeatable) [default: physical bounds].")
@click.option("--offset", type=float, default=None, metavar="S",
              help="Clock offset [s], t_glider = t_body + S [default: estimated].")
@click.option("--glider", default=None, metavar="SOURCE",
              help="The glider's MAVLink source name (or its IMU stream) [default: detected].")
@click.option("--imu", default=None, metavar="STREAM",
              help="The towed-body IMU stream [default: detected].")
@click.option("--pitch", default=None, metavar="STREAM:CHANNEL",
              help="Towed-body pitch [default: attitude:pitch from `trialkit attitude`].")
@click.option("--depth", default=None, metavar="STREAM:CHANNEL",
              help="Tow-point depth record [m, down] for heave [default: integrate acceleration].")
@click.option("--body-depth", default=None, metavar="STREAM:CHANNEL",
              help="Towed-body pressure (Pa, hPa, mbar, bar) or depth [m, down]; 'none' to leave "
                   "it out [default: a RUN's, or the one pressure channel on the towed body's "
                   "recorder].")
@click.option("--lead-depth", default=None, metavar="STREAM:CHANNEL",
              help="Lead-fish pressure or depth [default: a RUN's; 'none' to leave it out].")
@click.option("--tension", default=None, metavar="STREAM:CHANNEL",
              help="Tow tension [N] [default: a RUN's; 'none' to leave it out].")
@click.option("--alignment-sigma", type=float, default=0.25, show_default=True, metavar="DEG",
              help="1σ of the IMU's mounting alignment on the towed body [deg] (mean pitch).")
@click.option("--water-density", type=float, default=1025.0, show_default=True,
              metavar="KG_M3", help="Sea-water density turning pressure into depth [kg/m³].")
@click.option("--density-sigma", type=float, default=2.5, show_default=True, metavar="KG_M3",
              help="Its 1σ [kg/m³].")
@click.option("--p-atm", type=float, default=101325.0, show_default=True, metavar="PA",
              help="Atmospheric reference of an absolute pressure sensor [Pa] (0: gauge).")
@click.option("--p-atm-sigma", type=float, default=500.0, show_default=True, metavar="PA",
              help="Its 1σ [Pa] (the day's weather when no barometer logged it).")
@click.option("--depth-sigma", type=float, default=0.05, show_default=True, metavar="M",
              help="1σ of a depth or pressure sensor's offset [m].")
@click.option("--tension-sigma", type=float, default=0.02, show_default=True, metavar="FRAC",
              help="1σ of the load cell's calibration, relative to the mean tension.")
@click.option("--gps-offset-sigma", type=click.FloatRange(min=0.0), default=0.5,
              show_default=True, metavar="M",
              help="1σ of the tow point's along-track wander from the GPS antenna [m] (a wave "
                   "glider's float): the mean speed of a T s segment is known to √2·σ/T.")
@click.option("--tow-depth-sigma", type=click.FloatRange(min=0.0), default=0.5,
              show_default=True, metavar="M",
              help="1σ of the configured tow.depth [m] when no channel logs the tow point's "
                   "depth (--depth sets it from the record).")
@click.option("--validate", multiple=True, metavar="T0:T1",
              help="Held-out segment predicted with the fitted parameters and judged "
                   "(repeatable).")
@click.option("--weights", default=None, metavar="TARGET=W,...",
              help="Target weights (0 leaves one out): pitch_psd, accel_psd, pitch_mean, "
                   "depth_mean, lead_depth_mean, tension_mean, pitch_variance, "
                   "dominant_frequency (the last two only without pitch_psd) [default: 1 each].")
@click.option("--engine", type=click.Choice(["local", "dask"]), default="local",
              show_default=True, help="Where simulator runs go.")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Dask scheduler, tcp://HOST:PORT (with --engine dask).")
@click.option("--workers", type=int, default=None, help="Local processes [default: all cores].")
@click.option("--max-evals", type=int, default=100, show_default=True,
              help="Budget of simulator runs for the start scan and the optimiser.")
@click.option("--interval-evals", type=int, default=None, metavar="N",
              help="Budget of simulator runs for the intervals [default: 60 per fitted "
                   "parameter and segment]; past it, a verified surrogate or the Wald interval.")
@click.option("--scan", type=int, default=None, metavar="N",
              help="Points of the parallel start scan around the start [default: 2 per "
                   "parameter; 0: none].")
@overwrite_option
@json_option
@friendly(flags=FLAGS)
def calibrate_cmd(trial: str, segments: tuple[str, ...], config: str, sets: tuple[str, ...],
                  out: str | None, run_out: str | None, params: tuple[str, ...],
                  free_anyway: tuple[str, ...], identify_only: bool, bounds: tuple[str, ...],
                  offset: float | None, glider: str | None, imu: str | None, pitch: str | None,
                  depth: str | None, body_depth: str | None, lead_depth: str | None,
                  tension: str | None, alignment_sigma: float, water_density: float,
                  density_sigma: float, p_atm: float, p_atm_sigma: float, depth_sigma: float,
                  tension_sigma: float, gps_offset_sigma: float, tow_depth_sigma: float,
                  validate: tuple[str, ...], weights: str | None,
                  engine: str, scheduler: str | None, workers: int | None, max_evals: int,
                  interval_evals: int | None, scan: int | None, overwrite: bool,
                  as_json: bool) -> None:
    """Fit simulator parameters so the simulated towed body matches trial segments.

    Aligns the two recorders' clocks, drives the simulator with the glider's measured heave and
    surge (its mean speed, and the speed's and the tow point's depth uncertainty carried into
    every row), and compares the towed body's pitch and vertical-acceleration spectra, mean pitch,
    depth (from pressure), lead-fish depth and tension, each residual divided by its own
    standard error from the data (a χ²). Says first which parameters these data can identify
    (the others are held at their configured values, with the reason and what would identify
    them), fits the rest, gives profile-likelihood 95 % intervals, the χ² per target, and a
    verdict on --validate segments; writes FITTED.toml plus the calibrated RUN.

    \b
    Example:
      trialkit calibrate trial --segment 600:660 --config baseline --out fitted.toml \\
          --params vertical_cable.normal_drag,towed_body.moment_rate --validate 1200:1260
      trialkit calibrate run --segment 40:140 --identify-only
    """
    from ..simulator.adapter import load_config
    from ..simulator.calibrate import NoiseOptions, calibrate, output_paths

    if out is None and not identify_only:
        raise click.UsageError("Missing option '--out' (required unless --identify-only).")
    opts = NoiseOptions(sigma_alignment=math.radians(alignment_sigma),
                        water_density=water_density, sigma_density=density_sigma, p_atm=p_atm,
                        sigma_p_atm=p_atm_sigma, sigma_depth_sensor=depth_sigma,
                        sigma_tension=tension_sigma, sigma_gps_offset=gps_offset_sigma,
                        sigma_tow_depth=tow_depth_sigma)
    start = load_config(config, list(sets))
    names = comma_list(params)
    targets = None
    if out is not None and not identify_only:
        inputs = [trial, *([config] if Path(config).exists() else [])]
        # both outputs are claimed before the fit: a refused output costs nothing
        targets = output_paths(out, run_out, overwrite=overwrite, inputs=inputs)
    # the fit stops when it converges: the runs it takes are not known in advance, only the budget
    with progress(None, "calibrate", unit="runs", budget=max_evals, quiet=as_json) as bar:
        res = calibrate(trial, list(segments), start, params=names, bounds=list(bounds),
                        offset=offset, glider=glider, imu=imu, pitch=pitch, depth=depth,
                        body_depth=body_depth, lead_depth=lead_depth, tension=tension,
                        validate=list(validate), weights=weights, engine=engine,
                        scheduler=scheduler, workers=workers, max_evals=max_evals,
                        interval_evals=interval_evals, scan=scan, noise=opts,
                        free_anyway=comma_list(free_anyway) or (),
                        identify_only=identify_only, progress=bar.update)
    if targets is not None:
        res.write(*targets)
    if as_json:
        emit_json({"schema": "trialkit.calibrate/1", **res.to_dict()})
    elif identify_only:
        _print_identify(res)
    else:
        _print_result(res)


__all__ = ["FLAGS", "calibrate_cmd"]
