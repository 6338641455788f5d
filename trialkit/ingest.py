"""``trialkit ingest``: read input files into one Trial, losing nothing, counting all damage."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .errors import InputError
from .io import detect, get_reader
from .store import Trial, TrialWriter, open_trial


def ingest(
    inputs: Sequence[str | Path],
    out: str | Path,
    *,
    name: str | Sequence[str] | None = None,
    format: str | None = None,
    overwrite: bool = False,
    **options: Any,
) -> Trial:
    """Ingest files (MAVLink ``.tlog``, DataFlash ``.bin``, ``.mcap``, ``.csv``) into a new Trial.

    Parameters
    ----------
    inputs
        Input files; the format of each is detected from its content unless ``format`` is given.
    out
        The Trial folder to create (atomically: it appears only once complete).
    name
        Source name(s): one per input, default each file's stem. Streams are ``<source>/<name>``.
    format
        Force a reader (``mavlink``, ``dataflash``, ``mcap``, ``csv``) for every input.
    overwrite
        Replace an existing Trial at ``out``.
    **options
        Reader options: ``dialect`` (MAVLink, default ``ardupilotmega``), ``time_column`` and
        ``units`` (CSV), ...

    Returns
    -------
    Trial
        The new trial, opened.
    """
    paths = [Path(p) for p in inputs]
    if not paths:
        raise InputError(None, "INPUT", "at least one input file")
    if name is None:
        names = [p.stem for p in paths]
    elif isinstance(name, str):
        names = [name] if len(paths) == 1 else [f"{name}_{p.stem}" for p in paths]
    else:
        names = list(name)
        if len(names) != len(paths):
            raise InputError(None, "--name", f"one name per input ({len(paths)} inputs, {len(names)} names)")
    readers = [get_reader(format) if format else detect(p) for p in paths]
    with TrialWriter(out, overwrite=overwrite) as w:
        for p, n, r in zip(paths, names, readers, strict=True):
            if not p.is_file():
                raise InputError(p, None, "no such file")
            # a reader that hashes the bytes it reads spares the writer a second pass over the file
            sink = w.source(n, p, r.name, hashed_by_reader=getattr(r, "hashes_input", False))
            r.read(p, sink, **options)
        w.add_processing("ingest", inputs=[str(p) for p in paths], options=options)
    return open_trial(out)
