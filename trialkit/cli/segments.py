"""``trialkit segments``: the per-segment statistics table (DESIGN.md §4)."""

from __future__ import annotations

import click

from ..errors import InputError
from . import comma_list, emit_json, friendly, json_option
from .progress import progress

AUTO_KEYS = ("block_s", "min_duration_s", "mean_tol", "var_tol", "trend_tol", "false_alarm",
             "max_gap_s", "highpass_hz")
"""The settings of :func:`trialkit.segments.find_stationary` that ``--auto-set`` may change."""

FLAGS: dict[str, str] = {
    "segment": "--segment",
    "channel": "--channels",
    "input/output": "--input/--output",
    "fmin": "--fmin",
    **{k: f"--auto-set {k}" for k in AUTO_KEYS},
}
"""The parameters of :func:`trialkit.segments.segment_statistics` and this command's flags for them
(``trialkit report`` has the same)."""


def auto_options(sets: tuple[str, ...]) -> dict[str, float]:
    """The ``--auto-set KEY=VALUE`` items as keyword arguments of the ``--auto`` rule.

    Parameters
    ----------
    sets : tuple of str
        The ``KEY=VALUE`` items as given; KEY one of :data:`AUTO_KEYS`, VALUE a positive finite number
        in the setting's unit: [s] for ``block_s`` and ``min_duration_s``, [noise units] for
        ``mean_tol`` and ``var_tol``, [σ of the detrended signal] for ``trend_tol``, [–] for
        ``false_alarm``, [s] for ``max_gap_s``.

    Returns
    -------
    dict of str to float
        ``{KEY: VALUE}`` for :func:`trialkit.segments.find_stationary`.

    Raises
    ------
    InputError
        An item that is not ``KEY=VALUE`` with a known KEY and a positive finite number.
    """
    out: dict[str, float] = {}
    for item in sets:
        key, sep, val = item.partition("=")
        key = key.strip()
        if not sep or key not in AUTO_KEYS:
            raise InputError(None, f"--auto-set {item!r}",
                             f"expected KEY=VALUE with KEY one of {', '.join(AUTO_KEYS)}")
        try:
            v = float(val)
        except ValueError:
            raise InputError(None, f"--auto-set {item!r}", "expected a number") from None
        if not 0 < v < float("inf"):
            raise InputError(None, f"--auto-set {item!r}", "expected a positive finite number")
        out[key] = v
    return out


@click.command("segments")
@click.argument("trial", type=click.Path())
@click.option("--segment", "segments", multiple=True, metavar="NAME=T0:T1",
              help="A segment: seconds from the trial's first sample, or ISO-8601 times "
                   "(repeatable).")
@click.option("--auto", "auto", type=click.IntRange(min=1), metavar="N",
              help="Add the N longest stretches stationary in every channel.")
@click.option("--auto-set", "auto_sets", multiple=True, metavar="KEY=VALUE",
              help="A setting of the --auto rule (repeatable): block_s [s], min_duration_s [s], "
                   "mean_tol [sigma], var_tol [factor], trend_tol [sigma], false_alarm "
                   "[probability], max_gap_s [s], highpass_hz [Hz] (judge only the wave band "
                   "above it, without the slow motions).")
@click.option("--auto-channels", "auto_channels", multiple=True, metavar="STREAM:CHANNEL,...",
              help="Channels the --auto stretches must be stationary in, comma-separated or "
                   "repeated [default: --channels, --input and --output].")
@click.option("--channels", multiple=True, metavar="STREAM:CHANNEL,...",
              help="Channels to analyse, comma-separated or repeated "
                   "[default: attitude:pitch,attitude:roll].")
@click.option("--input", "input_", metavar="STREAM:CHANNEL",
              help="Transmissibility input (e.g. the glider's vertical acceleration).")
@click.option("--output", "output", metavar="STREAM:CHANNEL",
              help="Transmissibility output (e.g. the towed body's vertical acceleration).")
@click.option("--psd-seconds", type=click.FloatRange(min=0, min_open=True), metavar="S",
              help="Welch window [s] [default: per segment, <= 600 s and >= 8 windows].")
@click.option("--excitation", "excitation", type=click.FloatRange(min=0, min_open=True),
              metavar="HZ", help="Excitation frequency for the attenuation [default: the input's "
                                 "dominant frequency].")
@click.option("--fmin", "fmin", type=click.FloatRange(min=0), default=0.0, metavar="HZ",
              help="Lowest frequency for the dominant frequency (e.g. above a slow drift) [default: 0].")
@click.option("--harmonics", "n_harmonics", type=click.IntRange(1, 20), default=3,
              show_default=True, help="Orders reported (1 = the fundamental).")
@click.option("--atr-window", type=click.FloatRange(min=0, min_open=True), metavar="S",
              help="ATR window [s] [default: one dominant period].")
@click.option("--csv", "as_csv", is_flag=True, help="Print the table as CSV.")
@click.option("--markdown", "as_md", is_flag=True, help="Print the table as Markdown.")
@json_option
@friendly(flags=FLAGS)
def segments_cmd(trial: str, segments: tuple[str, ...], auto: int | None, auto_sets: tuple[str, ...],
                 auto_channels: tuple[str, ...], channels: tuple[str, ...],
                 input_: str | None, output: str | None, psd_seconds: float | None,
                 excitation: float | None, fmin: float, n_harmonics: int, atr_window: float | None,
                 as_csv: bool, as_md: bool, as_json: bool) -> None:
    """Per-segment statistics: mean, variance, ATR, dominant frequency, harmonics, transfer.

    The default table has the columns of the paper's Table 8 (degrees); --json prints everything in
    SI units (radians) with units named. Segments shorter than the PSD window are listed with the
    reason, never silently used; a segment reaching beyond the record is an error. With neither
    --segment nor --auto the whole record is one segment named "all".

    --auto N finds the N longest stretches whose mean and variance stay steady in every channel
    (change points by PELT on one-minute blocks, each change tested against the record's own noise
    at a stated false-alarm rate; see `trialkit.stationary`); every candidate is listed with what
    ended it and why it was kept or not. A towed body's pitch variance is mostly its slow motion
    (periods of minutes), which the sea state hardly sets: --auto-set highpass_hz=0.05 judges the
    wave band only.

    \b
    Examples:
      trialkit segments trial --segment I=60:590 --segment II=660:1190
      trialkit segments trial --auto 3 --json
      trialkit segments run --channels towed_body:pitch --input tow_point:az --output towed_body:az \\
          --excitation 0.25
      trialkit segments trial --auto 3 --auto-channels attitude:pitch,towed/depth:fluid_pressure
      trialkit segments trial --auto 3 --auto-set highpass_hz=0.05
    """
    from ..segments import segment_statistics
    from ..store import open_trial

    if sum((as_csv, as_md, as_json)) > 1:
        raise click.UsageError("choose one of --json, --csv, --markdown")
    t = open_trial(trial)
    # --auto N finds at most N stretches: until they are found the total is what was asked for
    total = len(segments) + (auto or 0)
    with progress(max(total, 1), "segments", unit="segments", quiet=as_json) as bar:
        table = segment_statistics(t, list(segments), comma_list(channels), auto=auto,
                                   input=input_, output=output, psd_seconds=psd_seconds,
                                   excitation_hz=excitation, n_harmonics=n_harmonics,
                                   atr_window_s=atr_window, fmin_hz=fmin,
                                   auto_options=auto_options(auto_sets),
                                   auto_channels=comma_list(auto_channels) or None,
                                   on_segment=lambda _r: bar.update(1))
    if as_json:
        emit_json(table.to_json())
    elif as_csv:
        click.echo(table.to_csv(), nl=False)
    elif as_md:
        click.echo(table.to_markdown())
    else:
        click.echo(table.to_text())
        if table.auto is not None:
            a = table.auto
            rule = a.get("rule", {})
            head = f"--auto {a['requested']}: {a.get('found', 0)} found on {a.get('channel')}"
            if rule.get("highpass_hz"):
                head += f" above {rule['highpass_hz']:.3g} Hz"
            if rule.get("threshold") is not None:
                head += (f" (blocks of {rule['block_s']:.3g} s; a change needs a likelihood ratio "
                         f">= {rule['threshold']:.3g}, false-alarm rate "
                         f"{100 * rule['false_alarm']:.3g} %)")
            click.echo("")
            click.echo(head + ("; candidates:" if a["candidates"] else ""))
            for c in a["candidates"]:
                mark = "+" if c["accepted"] else "-"
                ended = c["ended_by"]
                if c.get("change"):
                    ended += f": {c['change']['detail']}"
                click.echo(f"  {mark} {c['t0']:.1f}–{c['t1']:.1f} s ({c['duration_s']:.0f} s, "
                           f"ended by {ended}): {c['reason']}")
            if a.get("note"):
                click.echo(f"  {a['note']}")

