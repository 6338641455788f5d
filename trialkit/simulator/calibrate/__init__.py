"""Calibrate the simulator against sea-trial segments: fit parameters, say how well, check it.

What :func:`calibrate` does, in order:

1. **Clock alignment.** The glider's recorder and the towed body's are separate. The offset ``o``
   (``t_glider = t_body + o``) is 0 when both streams come from one recorder (a simulator RUN).
   Otherwise UTC stamps on both give the coarse alignment (else their first samples do), and the
   remaining offset is measured by cross-correlation: the starting simulation, driven by the
   glider's own record and so on the glider's clock, predicts the towed body's vertical
   acceleration and pitch; the measured ones are cross-correlated with them (both band-passed to
   the excited band; the clearer of the two is used), so the peak sits at ``o`` itself
   (``method="xcorr ..."``), with the time-delay-estimation bound σ = √((1 − ρ²)/(ρ²·2BT)) /
   (2π·f_rms) (Carter 1987). After the fit it is measured again against the fitted model (the
   rows compared are spectra and means, which a fraction of a second does not change, so the fit
   is not repeated). ``offset=`` overrides it (``method="given"``).
2. **Drive.** The tow point's motion over each segment, from the glider's own record: heave (a
   depth record when there is one, else the glider's vertical acceleration integrated twice in
   the frequency domain above a high-pass corner, as wave buoys do) and the along-track velocity
   (its acceleration integrated once above 0.04 Hz, the GPS velocity below; the mean speed the
   GPS's mean along the track). The simulator starts up to ``spinup_s`` (120 s) before the
   segment, from the record itself (:func:`~trialkit.simulator.calibrate.features.make_drive`).
3. **Rows and their standard errors** (:mod:`.residuals`): the towed body's pitch and
   vertical-acceleration log-PSDs as band means of 4 bins over the excited band, mean pitch, mean
   depth from pressure (density and atmospheric reference stated), lead-fish depth and tow
   tension where logged; each row simulated − measured divided by its own SE from the data (a
   Welch estimate's ν, bin correlation and the coherence of simulated and measured outputs; a
   mean's correlation time and its stated systematic parts), so the misfit is a χ².
4. **Identifiability, then the fit, the intervals** (:mod:`.fit`): which parameters the rows can
   pin down, from the SE-scaled sensitivities at the start (2n + 1 runs, before the fit spends
   any); the others are held at their configured values with the reason and the data that would
   identify them. The rest are fitted (:func:`scipy.optimize.least_squares`, SEs held fixed, then
   recomputed at the optimum for one more pass) and get profile-likelihood intervals (a verified
   quadratic surrogate or the Wald interval where the run budget ends). Several segments may be
   fitted jointly (one parameter set; the systematic parts shared by all segments counted once).
5. **Validation** (:mod:`.validation`): the same rows and χ² on every ``validate`` segment, and
   one verdict line.
6. **Outputs.** :func:`calibrate` computes; :meth:`CalibrationResult.write` writes a FITTED.toml
   (the effective configuration with the fitted values and the segment's mean speed, held
   parameters only as comments; loaded and solved for its steady state before it is written) and
   the calibrated RUN. :func:`identify_parameters` is step 4's analysis alone.

The modules, one job each: :mod:`~trialkit.simulator.calibrate.records` (the trial's records),
:mod:`~trialkit.simulator.calibrate.alignment` (the clock offset),
:mod:`~trialkit.simulator.calibrate.features` (the drive, the excited band, features and rows of a
segment), :mod:`~trialkit.simulator.calibrate.residuals` (targets, standard errors, the χ² vector),
:mod:`~trialkit.simulator.calibrate.noise` (standard errors from the data),
:mod:`~trialkit.simulator.calibrate.model` (the model calibration runs),
:mod:`~trialkit.simulator.calibrate.parameters` (the parameter vector),
:mod:`~trialkit.simulator.calibrate.objective` (simulations batched, residual vectors),
:mod:`~trialkit.simulator.calibrate.identify` (identifiability),
:mod:`~trialkit.simulator.calibrate.profile` (profile intervals),
:mod:`~trialkit.simulator.calibrate.fit` (the fit's steps and results),
:mod:`~trialkit.simulator.calibrate.validation` (held-out segments, the verdict),
:mod:`~trialkit.simulator.calibrate.signals` (resampling, band-pass, heave); this face holds
:func:`calibrate` and its result.
"""

from __future__ import annotations

import math
import time
import tomllib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from ...errors import InputError
from ...spans import parse_span as parse_segment
from ...store import Trial
from .. import adapter
from ..parallel import Runner
from .alignment import DEFAULT_MAX_LAG_S, ClockOffset, align, correlation_lag
from .errors import CalibrationError
from .features import (
    DEFAULT_BAND_DB,
    DEFAULT_FS_HZ,
    DEFAULT_SPINUP_S,
    Band,
    Features,
    SegmentData,
    excited_band,
    features,
    make_drive,
    psd_window,
    segment_data,
    segment_noise,
    segment_rows,
    simulated_features,
)
from .fit import (
    LEVEL,
    Chi2,
    FittedParameter,
    HeldParameter,
    SegmentFit,
    SegmentMisfit,
    check_free_anyway,
    fit_segment,
    fit_segments,
    identify_start,
    misfit_of,
    obj_residuals_every,
)
from .model import Drive, Model, Response, TowsimModel, ok, response_from_streams, run_task
from .objective import Objective
from .parameters import (
    DEFAULT_PARAMETERS,
    PHYSICAL_BOUNDS,
    Parameters,
    ParamSpec,
    param_specs,
    parse_bounds,
    parse_weights,
)
from .records import BodyRecord, ChannelRecord, GliderRecord, body_record, glider_record, is_run
from .residuals import (
    DEFAULT_WEIGHTS,
    TARGETS,
    NoiseOptions,
    ResidualBlock,
    Residuals,
    effective_weights,
)
from .signals import (
    DEFAULT_HIGHPASS_HZ,
    along_track_acceleration,
    heave_from_acceleration,
    resample,
    surge_from_acceleration,
    uniform_grid,
    vertical_acceleration,
)
from .validation import ValidationVerdict, validate_segments, verdict

if TYPE_CHECKING:
    from ...outputs import Target

FloatArray = npt.NDArray[np.float64]


def output_paths(out: str | Path, run_out: str | Path | None = None, *, overwrite: bool = False,
                 inputs: Sequence[str | Path] = ()) -> tuple[Target, Target]:
    """Claim where :meth:`CalibrationResult.write` writes, before the fit (:mod:`trialkit.outputs`).

    Parameters
    ----------
    out
        The FITTED.toml to write.
    run_out
        The calibrated RUN folder (default: ``<stem>-run`` beside ``out``).
    overwrite
        Replace existing outputs (only a FITTED.toml and a RUN that trialkit wrote).
    inputs
        The calibration's input files and folders (the trial, a configuration file): neither output
        may be one of them, nor hold or lie inside one.

    Returns
    -------
    tuple of trialkit.outputs.Target
        The FITTED.toml and the RUN folder; pass them to :meth:`CalibrationResult.write`.

    Raises
    ------
    InputError
        An output exists and may not be replaced, is an input, or both are one path.
    """
    from ...outputs import claim

    out = Path(out)
    run_path = Path(run_out) if run_out is not None else out.with_name(f"{out.stem}-run")
    fitted = claim(out, kind="calibration", inputs=inputs, overwrite=overwrite)
    run = adapter.claim_run(run_path, overwrite=overwrite, inputs=[*inputs, out], param="run_out")
    return fitted, run


@dataclass
class CalibrationResult:
    """What :func:`calibrate` found (``to_dict`` is the ``--json`` document); :meth:`write` saves it.

    Attributes
    ----------
    parameters
        Fitted parameters with their intervals, methods and verdicts.
    clock
        The clock offset used.
    fit
        Misfits and χ² per target on the (first) calibration segment, before and after.
    validation
        Misfits and χ² on every validation segment with the starting and the fitted parameters.
    flat_directions
        Directions of parameter space the data cannot pin at the start:
        ``{"name", "sigma_log", "components"}`` (components: parameter → weight of the unit vector
        in fitting coordinates).
    converged, message, evaluations, iterations
        The optimiser's outcome and the number of simulator runs.
    residual_sigma
        s = √(χ²/ν) [–].
    timing
        Wall-clock split [s]: ``total_s``, ``simulation_s`` (waiting for simulator batches),
        ``simulation_compute_s`` (sum of the runs' own compute time), ``other_s``, and the
        phases ``identify_s``, ``fit_s``, ``intervals_s``.
    engine
        Where the simulations ran.
    streams
        The trial's streams used.
    fitted_values
        Key → fitted value (the key's unit); held parameters are not in it.
    held
        Parameters held at their configured values, with the reason and what would identify them.
    identifiability
        The analysis at the start (per parameter, the directions, the held and identified lists).
    identifiability_text
        The same as a table.
    chi2
        The fit's χ² per target and overall, with its degrees of freedom and any scaling.
    fits
        Misfits on every fitted segment (several for a joint fit).
    verdict
        The validation verdict.
    noise_options
        The stated parts of the noise model.
    noise
        Per fitted segment, every row's SE and how it came about.
    profile
        How the intervals were computed.
    considered
        Per fitted parameter, the 1σ [log units] the held parameters' uncertainty added to its
        interval, and each held parameter's part.
    identify_only
        Only the identifiability analysis was run (nothing fitted; :meth:`write` refuses).
    fitted_config, run, config_text
        The FITTED.toml and RUN folder written by :meth:`write`, and the TOML text (or None / "").
    model, segment, trial
        What :meth:`write` needs: the calibration model, the (first) fitted segment, the trial.
    """

    parameters: list[FittedParameter]
    clock: ClockOffset
    fit: SegmentMisfit
    validation: list[SegmentMisfit]
    flat_directions: list[dict[str, Any]]
    converged: bool
    message: str
    evaluations: int
    iterations: int
    residual_sigma: float
    timing: dict[str, float]
    engine: str
    streams: dict[str, str]
    fitted_values: dict[str, float]
    held: list[HeldParameter] = field(default_factory=list)
    identifiability: dict[str, Any] = field(default_factory=dict)
    identifiability_text: str = ""
    chi2: Chi2 | None = None
    fits: list[SegmentMisfit] = field(default_factory=list)
    verdict: ValidationVerdict | None = None
    noise_options: NoiseOptions = field(default_factory=NoiseOptions)
    noise: list[dict[str, Any]] = field(default_factory=list)
    profile: dict[str, Any] | None = None
    considered: dict[str, dict[str, float]] = field(default_factory=dict)
    identify_only: bool = False
    fitted_config: Path | None = None
    run: Path | None = None
    config_text: str = ""
    model: Model | None = field(default=None, repr=False, compare=False)
    segment: SegmentData | None = field(default=None, repr=False, compare=False)
    trial: Path | None = field(default=None, repr=False, compare=False)

    def to_dict(self) -> dict[str, Any]:
        """The result as the ``trialkit calibrate --json`` document (SI units, seconds)."""
        return {
            "parameters": [p.to_dict() for p in self.parameters],
            "held": [h.to_dict() for h in self.held],
            "identifiability": self.identifiability,
            "clock_offset": self.clock.to_dict(),
            "fit": self.fit.to_dict(),
            "fits": [f.to_dict() for f in self.fits],
            "chi2": None if self.chi2 is None else self.chi2.to_dict(),
            "validation": [v.to_dict() for v in self.validation],
            "validation_verdict": None if self.verdict is None else self.verdict.to_dict(),
            "flat_directions": self.flat_directions,
            "converged": self.converged,
            "message": self.message,
            "evaluations": self.evaluations,
            "iterations": self.iterations,
            "residual_sigma": self.residual_sigma,
            "targets": {k: {"unit": v[0], "what": v[1]} for k, v in TARGETS.items()},
            "noise_model": self.noise_options.to_dict(),
            "noise": self.noise,
            "profile": self.profile,
            "held_considered": self.considered,
            "identify_only": self.identify_only,
            "timing": self.timing,
            "engine": self.engine,
            "streams": self.streams,
            "fitted_config": None if self.fitted_config is None else str(self.fitted_config),
            "run": None if self.run is None else str(self.run),
        }

    def write(self, out: str | Path | Target, run_out: str | Path | Target | None = None, *,
              overwrite: bool = False) -> CalibrationResult:
        """Write FITTED.toml and the calibrated RUN.

        FITTED.toml is the effective configuration with the fitted values and the (first)
        segment's mean tow speed, headed by comments saying what it was fitted to, each fitted
        parameter's interval and how it was found, and each held parameter (which keeps its
        configured value: ``# KEY = v held at its configured value: <reason>; would be identified
        by <target>``); it is loaded back and solved for its steady state before it is written,
        so it always runs. The RUN is the fitted simulator driven by the segment's measured
        tow-point motion; its manifest records the calibration (trial, segment, clock offset, time
        origin, fitted and held values), so ``trialkit compare`` lines it up with the trial.

        Both are claimed like every trialkit output (:mod:`trialkit.outputs`), the RUN committed
        first: a failure leaves neither.

        Parameters
        ----------
        out
            The FITTED.toml to write, or its target from :func:`output_paths`.
        run_out
            The calibrated RUN folder (default: ``<stem>-run`` beside ``out``), or its target.
        overwrite
            Replace existing outputs (only a FITTED.toml and a RUN trialkit wrote).

        Returns
        -------
        CalibrationResult
            This result, with :attr:`fitted_config`, :attr:`run` and :attr:`config_text` set.

        Raises
        ------
        InputError
            An output exists and may not be replaced (:class:`~trialkit.outputs.OutputExistsError`).
        CalibrationError
            The fit was not made with the bundled simulator (:class:`TowsimModel`), or this is
            an identifiability analysis only.
        """
        mdl, seg = self.model, self.segment
        if self.identify_only:
            raise CalibrationError("an identifiability analysis fits nothing and writes nothing")
        if not isinstance(mdl, TowsimModel) or seg is None:
            raise CalibrationError("only a fit of the bundled simulator (TowsimModel) can be "
                                   "written as FITTED.toml and a calibrated RUN")
        from ...outputs import Target

        if isinstance(out, Target) and isinstance(run_out, Target):
            fitted_t, run_t = out, run_out
        elif isinstance(out, Target) or isinstance(run_out, Target):
            raise TypeError("give both targets of output_paths(), or paths")
        else:
            fitted_t, run_t = output_paths(out, run_out, overwrite=overwrite,
                                            inputs=[] if self.trial is None else [self.trial])
        cfg = mdl.fitted_config(self.fitted_values, seg.drive.speed, seg.drive.tow_depth)
        text = adapter.dump_config(cfg)
        labels = ", ".join(f.label for f in self.fits) if self.fits else seg.label
        header = [f"# trialkit calibrate: fitted to {self.trial} segment{'s' if len(self.fits) > 1 else ''} "
                  f"{labels} s",
                  f"# (mean tow speed {seg.drive.speed:.3f} m/s; clock offset "
                  f"{self.clock.offset_s:.3f} ± {self.clock.uncertainty_s:.3f} s, "
                  f"{self.clock.method})"]
        if self.chi2 is not None:
            header.append(f"# χ² = {self.chi2.total:.4g} for ν = {self.chi2.dof} "
                          f"(p = {self.chi2.p_value:.3g})"
                          + (f", intervals scaled by s² = {self.chi2.scale_factor:.3g}"
                             if self.chi2.scaled else ""))
        for p in self.parameters:
            flag = {"identified": "", "constrained": "  [constrained: not identified to ±15 %]"}.get(
                p.verdict, "  [not identified by these data; fitted because asked to]")
            header.append(f"# {p.name} = {p.value:.6g}, 95 % {p.interval} ({p.method}; start "
                          f"{p.start:.6g}){flag}")
        for h in self.held:
            header.append(h.comment())
        if self.verdict is not None:
            header.append(f"# validation: {self.verdict.text}")
        full = "\n".join(header) + "\n\n" + text
        # never write a configuration that does not run: reload it and solve its steady state first
        adapter.steady(adapter.load_config(tomllib.loads(full)))
        result = mdl.simulate(self.fitted_values, seg.drive)
        calibration = {
            "trial": str(self.trial), "segment": [seg.t0, seg.t1], "label": seg.label,
            "time_origin": seg.drive.t_start, "clock_offset_s": self.clock.offset_s,
            "fitted": self.fitted_values, "held": {h.name: h.value for h in self.held},
            "spinup_s": seg.drive.spinup_s,
        }
        with fitted_t.building() as tmp:  # a failure while either is built leaves neither
            tmp.write_text(full, encoding="utf-8")
            adapter.write_run(result, run_t, extra={"calibration": calibration})
        out = Path(fitted_t.shown or fitted_t.path)
        run_path = Path(run_t.shown or run_t.path)
        self.fitted_config = out
        self.run = run_path
        self.config_text = full
        return self


@dataclass
class _Setup:
    trial: Trial
    glider: GliderRecord
    body: BodyRecord
    spans: list[tuple[float, float]]
    vspans: list[tuple[float, float]]
    model: Model
    params: Parameters
    weights: dict[str, float]
    origin: float


def _setup(trial: Trial | str | Path, segment: Any, config: Any, *, params: Sequence[str] | None,
           bounds: Sequence[str] | Mapping[str, tuple[float, float]] | None, glider: str | None,
           imu: str | None, pitch: str | None, depth: str | None, body_depth: str | None,
           lead_depth: str | None, tension: str | None,
           validate: Sequence[str | tuple[float, float]],
           weights: Sequence[str] | Mapping[str, float] | str | None, model: Model | None,
           fs: float, band_db: float, f_highpass: float | None,
           free_anyway: Sequence[str]) -> _Setup:
    tr = trial if isinstance(trial, Trial) else Trial(trial)
    gl = glider_record(tr, glider, depth=depth)
    bo = body_record(tr, imu, pitch=pitch, body_depth=body_depth, lead_depth=lead_depth,
                     tension=tension)
    origin = gl.origin
    segs = [segment] if isinstance(segment, str | tuple) else list(segment)
    if not segs:
        raise InputError(None, "`segment`", "give at least one segment T0:T1")
    spans = [gl.span(sg) if isinstance(sg, str) else (float(sg[0]), float(sg[1])) for sg in segs]
    vspans = [gl.span(v, param="validate") if isinstance(v, str) else v for v in validate]
    mdl: Model = model if model is not None else TowsimModel(config)
    if isinstance(mdl, TowsimModel) and len(bo.t_acc) > 1:
        # the simulated IMU sampled as the trial's was: what aliases into the band aliases alike
        mdl = mdl.sampled_like(round(1.0 / float(np.median(np.diff(bo.t_acc))), 6))
    names = list(params) if params else list(DEFAULT_PARAMETERS)
    pv = param_specs(mdl, names, parse_bounds(bounds))
    check_free_anyway(free_anyway, pv.names)
    w = parse_weights(weights)
    for param, (t0, t1) in [("segment", sp) for sp in spans] + [("validate", v) for v in vspans]:
        label = f"{t0 - origin:g}:{t1 - origin:g}"
        if gl.t_acc[0] > t0 + 1e-6 or gl.t_acc[-1] < t1 - 1e-6:
            raise InputError(tr.path, f"`{param}` {label}",
                             f"outside the trial (glider record {gl.t_acc[0] - origin:.3f}.."
                             f"{gl.t_acc[-1] - origin:.3f} s from its start)")
        # no excitation is bad input: say so before any run is spent
        grid = uniform_grid(t0, t1, fs)
        excited_band(resample(gl.t_acc, gl.a_up, grid), fs, psd_window(t1 - t0), band_db=band_db,
                     f_highpass=DEFAULT_HIGHPASS_HZ if f_highpass is None else f_highpass,
                     label=label)
    return _Setup(tr, gl, bo, spans, vspans, mdl, pv, w, origin)


def _label(a: float, b: float, origin: float) -> str:
    return f"{a - origin:g}:{b - origin:g}"


def calibrate(
    trial: Trial | str | Path,
    segment: str | tuple[float, float] | Sequence[str | tuple[float, float]],
    config: Any = "baseline",
    *,
    params: Sequence[str] | None = None,
    bounds: Sequence[str] | Mapping[str, tuple[float, float]] | None = None,
    offset: float | None = None,
    glider: str | None = None,
    imu: str | None = None,
    pitch: str | None = None,
    depth: str | None = None,
    body_depth: str | None = None,
    lead_depth: str | None = None,
    tension: str | None = None,
    validate: Sequence[str | tuple[float, float]] = (),
    weights: Sequence[str] | Mapping[str, float] | str | None = None,
    engine: str = "local",
    scheduler: Any = None,
    workers: int | None = None,
    max_evals: int = 100,
    interval_evals: int | None = None,
    scan: int | None = None,
    spinup_s: float = DEFAULT_SPINUP_S,
    f_highpass: float | None = None,
    fs: float = DEFAULT_FS_HZ,
    band_db: float = DEFAULT_BAND_DB,
    noise: NoiseOptions | None = None,
    free_anyway: Sequence[str] = (),
    identify_only: bool = False,
    model: Model | None = None,
    progress: Callable[[int], None] | None = None,
) -> CalibrationResult:
    """Fit simulator parameters to one or several trial segments; see the module notes.

    Computes only: :meth:`CalibrationResult.write` writes FITTED.toml and the calibrated RUN.

    Parameters
    ----------
    trial
        The sea trial (or a simulator RUN) to fit.
    segment
        ``"T0:T1"`` seconds from the trial's first sample (or ``"ISO/ISO"``), or absolute
        (t0, t1) [s] on the glider's clock; a list of them is fitted jointly (one parameter set,
        each segment driven by its own speed and heave).
    config
        Starting simulator configuration (bundled name, TOML path, mapping or ``towsim.Config``).
    params
        Configuration keys to fit (default :data:`DEFAULT_PARAMETERS`); those the data cannot
        identify are held at their configured values.
    bounds
        ``["key=lo:hi", ...]`` or key → ``(lo, hi)`` (the key's unit), overriding
        :data:`PHYSICAL_BOUNDS`; they must lie within the key's valid range.
    offset
        Clock offset [s] (t_glider = t_body + offset), overriding the estimate.
    glider, imu, pitch, depth
        Stream mapping for sea trials (see :func:`glider_record`, :func:`body_record`); a RUN needs
        none. ``depth`` is the tow point's depth record (for heave).
    body_depth, lead_depth, tension
        ``STREAM:CHANNEL`` of the towed body's pressure or depth, the lead fish's, and the tow
        tension (:func:`body_record`; ``"none"`` leaves one out). Default: a RUN's own; a sea
        trial's one pressure channel on the towed body's recorder.
    validate
        Held-out segments (as ``segment``) predicted with the fitted parameters, and judged.
    weights
        Target weights [–] (``"accel_psd=0"`` leaves a target out), see :data:`TARGETS`.
    engine, scheduler, workers
        Where the simulations run (:class:`trialkit.simulator.parallel.Runner`).
    max_evals
        Budget of simulator runs for the start scan and the optimiser (the identifiability
        analysis, 2n + 1 runs, comes first and on top).
    interval_evals
        Budget of simulator runs for the intervals (default 60 per fitted parameter and
        segment); where it ends, a verified surrogate or the Wald interval.
    scan
        Points of the start scan (default 2 per parameter; 0: none): a scrambled-Sobol design of
        ×/÷ 1.4 around the start, run in parallel, whose best point starts the optimiser.
    spinup_s
        Longest simulated time [s] before each segment (the record before it, as far as it goes;
        a segment with less than 20 s before it gets the record mirrored in time).
    f_highpass
        Heave high-pass corner [Hz] (default: the lower edge of the excited band, at least
        :data:`DEFAULT_HIGHPASS_HZ`).
    fs
        Comparison rate [Hz].
    band_db
        The excited band spans where the glider's acceleration PSD is within this many dB of
        its peak.
    noise
        The stated systematic parts (IMU alignment, density, atmospheric reference, sensor
        offsets; :class:`NoiseOptions`).
    free_anyway
        Keys fitted even when the data cannot identify them (reported as not identified).
    identify_only
        Stop after the identifiability analysis (nothing fitted, nothing to write).
    model
        A calibration model (default :class:`TowsimModel` of ``config``).
    progress
        Called with the number of simulator runs finished in each batch.

    Returns
    -------
    CalibrationResult

    Raises
    ------
    InputError
        Segment outside the trial, missing streams (named, with the mapping parameters), a depth
        channel without a unit.
    ConfigError
        Unknown parameter, bounds outside the key's range or excluding the start, bad weights.
    CalibrationError
        A segment with no excitation; the optimiser did not converge.
    """
    opts = noise or NoiseOptions()
    st = _setup(trial, segment, config, params=params, bounds=bounds, glider=glider, imu=imu,
                pitch=pitch, depth=depth, body_depth=body_depth, lead_depth=lead_depth,
                tension=tension, validate=validate, weights=weights, model=model, fs=fs,
                band_db=band_db, f_highpass=f_highpass, free_anyway=free_anyway)
    gl, bo, mdl, pv, w, origin = st.glider, st.body, st.model, st.params, st.weights, st.origin
    start = pv.start
    t0, t1 = st.spans[0]

    def cut(label: str, a: float, b: float, offset_s: float) -> SegmentData:
        return segment_data(label, gl, bo, a, b, offset_s, spinup_s=spinup_s, fs=fs,
                            f_highpass=f_highpass, band_db=band_db, options=opts)

    with Runner(engine, scheduler, workers) as runner:

        def reference(at: Mapping[str, float] = start) -> dict[str, FloatArray]:
            band = excited_band(resample(gl.t_acc, gl.a_up, uniform_grid(t0, t1, fs)), fs,
                                psd_window(t1 - t0))
            f_hp = max(DEFAULT_HIGHPASS_HZ, band.fmin) if f_highpass is None else f_highpass
            d = make_drive(gl, t0, t1, spinup_s=spinup_s, fs=fs, f_highpass=f_hp)
            resp = ok(runner.map(run_task, [(mdl, dict(at), d)])[0])
            ts = uniform_grid(t0, t1, fs) - d.t_start
            return {"accel": resample(resp.t_accel, resp.accel, ts),
                    "pitch": resample(resp.t_pitch, resp.pitch, ts)}

        clock = align(gl, bo, t0, t1, offset=offset, reference=reference, fs=fs)
        segs = [cut(_label(a, b, origin), a, b, clock.offset_s) for a, b in st.spans]
        n = len(pv)
        if identify_only:
            obj = Objective(mdl, pv, segs, w, runner, progress=progress)
            mdl.check(start)
            t_id = time.perf_counter()
            sa = identify_start(obj, free_anyway)
            t_id = time.perf_counter() - t_id
            res = SegmentFit(
                values={}, parameters=[], held=sa.held, flat_directions=[
                    {"name": d.name(), "sigma_log": d.sigma if math.isfinite(d.sigma) else None,
                     "sigma_relative": d.sigma if math.isfinite(d.sigma) else None,
                     "components": d.components} for d in sa.analysis.directions if not d.pinned],
                fit=_start_misfit(obj, segs[0]), validation=[], converged=True,
                message="identifiability only", evaluations=obj.runs, iterations=0,
                residual_sigma=math.nan,
                timing={"total_s": t_id, "simulation_s": obj.sim_wall,
                        "simulation_compute_s": obj.sim_compute,
                        "other_s": t_id - obj.sim_wall, "identify_s": t_id},
                identifiability={**sa.analysis.to_dict(), "runs": sa.runs,
                                 "free": [pv.names[i] for i in sa.free]},
                identifiability_text=sa.analysis.to_text(), fits=[_start_misfit(obj, s)
                                                                   for s in segs])
            engine_desc = runner.describe()
            return CalibrationResult(
                parameters=[], clock=clock, fit=res.fit, validation=[],
                flat_directions=res.flat_directions, converged=True, message=res.message,
                evaluations=res.evaluations, iterations=0, residual_sigma=math.nan,
                timing=res.timing, engine=engine_desc, streams={**gl.streams, **bo.streams},
                fitted_values={}, held=res.held, identifiability=res.identifiability,
                identifiability_text=res.identifiability_text, fits=res.fits,
                noise_options=opts, identify_only=True, model=mdl, segment=segs[0],
                trial=st.trial.path)
        res = fit_segments(mdl, segs, pv, weights=w, runner=runner, max_evals=max_evals,
                           interval_evals=interval_evals, free_anyway=free_anyway,
                           progress=progress, scan=2 * n if scan is None else scan)
        if not res.converged:
            raise CalibrationError(
                f"the fit did not converge in {res.evaluations} simulator runs ({res.message}); "
                "fit fewer `params`, give a longer `segment`, or raise `max_evals`")
        if clock.method.startswith("xcorr") and res.joint_values:
            # measured again against the fitted model (the rows are spectra and means, which a
            # fraction of a second does not change: the fit stands)
            again = align(gl, bo, t0, t1, reference=lambda: reference({**start,
                                                                       **res.joint_values}),
                          fs=fs)
            moved = abs(again.offset_s - clock.offset_s)
            clock = replace(again, uncertainty_s=math.hypot(again.uncertainty_s, 0.5 * moved))
            segs[0] = cut(segs[0].label, t0, t1, clock.offset_s)
        vals = [cut(_label(a, b, origin), a, b, clock.offset_s) for a, b in st.vspans]
        scale = res.chi2.scale_factor if res.chi2 is not None and res.chi2.scaled else 1.0
        if vals:
            res.validation = validate_segments(mdl, start, {**start, **res.joint_values}, vals, w,
                                               runner, specs=res.free_specs, v_hat=res.v_hat,
                                               cov=res.covariance)
            res.evaluations += (2 + len(res.free_specs)) * len(vals)
        verdict_ = verdict(res.validation, scale=scale)
        engine_desc = runner.describe()
    return CalibrationResult(
        parameters=res.parameters, clock=clock, fit=res.fit, validation=res.validation,
        flat_directions=res.flat_directions, converged=res.converged, message=res.message,
        evaluations=res.evaluations, iterations=res.iterations,
        residual_sigma=res.residual_sigma, timing=res.timing, engine=engine_desc,
        streams={**gl.streams, **bo.streams}, fitted_values=res.values, held=res.held,
        identifiability=res.identifiability, identifiability_text=res.identifiability_text,
        chi2=res.chi2, fits=res.fits, verdict=verdict_, noise_options=opts, noise=res.noise,
        profile=res.profile, considered=res.considered, model=mdl, segment=segs[0],
        trial=st.trial.path)


def _start_misfit(obj: Objective, seg: SegmentData) -> SegmentMisfit:
    k = obj.segments.index(seg)
    r0 = obj_residuals_every(obj, obj.params.u_start(), k)
    return misfit_of(seg.label, seg, r0, r0, obj.weights)


def identify_parameters(trial: Trial | str | Path,
                        segment: str | tuple[float, float] | Sequence[str | tuple[float, float]],
                        config: Any = "baseline", **kwargs: Any) -> CalibrationResult:
    """The identifiability analysis alone: which parameters these data can pin down, no fit.

    Parameters
    ----------
    trial
        The sea trial or RUN.
    segment
        As :func:`calibrate`.
    config
        As :func:`calibrate`.
    **kwargs
        As :func:`calibrate` (``identify_only`` is set).

    Returns
    -------
    CalibrationResult
        With :attr:`~CalibrationResult.identifiability` and the parameters that would be held;
        nothing fitted.
    """
    return calibrate(trial, segment, config, identify_only=True, **kwargs)


__all__ = [
    "DEFAULT_BAND_DB",
    "DEFAULT_FS_HZ",
    "DEFAULT_HIGHPASS_HZ",
    "DEFAULT_MAX_LAG_S",
    "DEFAULT_PARAMETERS",
    "DEFAULT_SPINUP_S",
    "DEFAULT_WEIGHTS",
    "LEVEL",
    "PHYSICAL_BOUNDS",
    "TARGETS",
    "Band",
    "BodyRecord",
    "CalibrationError",
    "CalibrationResult",
    "ChannelRecord",
    "Chi2",
    "ClockOffset",
    "Drive",
    "Features",
    "FittedParameter",
    "GliderRecord",
    "HeldParameter",
    "Model",
    "NoiseOptions",
    "ParamSpec",
    "Parameters",
    "ResidualBlock",
    "Residuals",
    "Response",
    "SegmentData",
    "SegmentFit",
    "SegmentMisfit",
    "TowsimModel",
    "Trial",
    "ValidationVerdict",
    "align",
    "along_track_acceleration",
    "body_record",
    "calibrate",
    "correlation_lag",
    "effective_weights",
    "excited_band",
    "features",
    "fit_segment",
    "fit_segments",
    "glider_record",
    "heave_from_acceleration",
    "identify_parameters",
    "is_run",
    "make_drive",
    "output_paths",
    "param_specs",
    "parse_bounds",
    "parse_segment",
    "parse_weights",
    "psd_window",
    "resample",
    "response_from_streams",
    "segment_data",
    "segment_noise",
    "segment_rows",
    "simulated_features",
    "surge_from_acceleration",
    "uniform_grid",
    "validate_segments",
    "verdict",
    "vertical_acceleration",
]
