"""DataFlash text (.log) ingest: trialkit vs pymavlink DFReader_text, side by side in one run.

Generates ``benchmarks/work/bench_text_<N>.log`` (about N lines: the binary benchmark log's mix of
IMU 100 Hz, ATT 50 Hz, BARO 10 Hz, GPS 5 Hz, PARM, MSG and the FMT/FMTU/UNIT/MULT header, written
as text by ``tests/data/gen_dataflash_text``), then alternates, ``--repeat`` times each:

* **DFReader_text**: ``DFReader.DFReader_text(path)`` (its index and clock passes included) and a
  ``recv_match()`` loop until None, reading every field of every message (``to_dict``: the text
  reader converts a field only when it is read);
* **trialkit decode**: ``trialkit.io.dataflash_text.decode_file`` into a sink that drops the rows
  (what the reader itself costs);
* **trialkit ingest**: ``trialkit.ingest([path], out)`` end to end (detection, sha256, decoding,
  Parquet and ``trial.json``).

Timed as process CPU seconds (user+sys) and wall seconds; the median of the runs is printed.

Usage::

    .venv/bin/python benchmarks/bench_dataflash_text.py [--lines 100000] [--repeat 5]
"""

from __future__ import annotations

import argparse
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests" / "data"))

import gen_dataflash_text  # noqa: E402


class _NullSink:
    """Drops the rows; keeps what the reader reports."""

    def __init__(self) -> None:
        self.time_base = "source"
        self.rows = 0

    def append(self, stream: str, table: Any, units: Any, **_: Any) -> None:
        self.rows += len(table["t"])

    def count(self, *a: Any, **k: Any) -> None:
        pass

    def skipped(self, *a: Any) -> None:
        pass

    def note(self, text: str) -> None:
        pass


def run_dfreader_text(path: Path) -> int:
    from pymavlink import DFReader

    r = DFReader.DFReader_text(str(path))
    n = 0
    while (m := r.recv_match()) is not None:
        m.to_dict()
        n += 1
    return n


def run_decode(path: Path) -> int:
    from trialkit.io import dataflash_text

    return dataflash_text.decode_file(path, _NullSink())  # type: ignore[arg-type]


def run_ingest(path: Path) -> int:
    import trialkit

    with tempfile.TemporaryDirectory() as d:
        tr = trialkit.ingest([path], Path(d) / "T", name="bench")
        return int(tr.manifest["ledger"]["bench"]["totals"]["kept"])


def _timed(fn: Any, path: Path) -> tuple[float, float, int]:
    c0, w0 = time.process_time(), time.perf_counter()
    n = fn(path)
    return time.process_time() - c0, time.perf_counter() - w0, n


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--lines", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    work = HERE / "work"
    work.mkdir(exist_ok=True)
    path = work / f"bench_text_{a.lines}.log"
    if not path.exists():
        tmp = path.with_suffix(".tmp")
        gen_dataflash_text.generate_benchmark(tmp, a.lines)
        shutil.move(tmp, path)
    nlines = path.read_bytes().count(b"\n")
    print(f"{path.name}: {nlines} lines, {path.stat().st_size / 1e6:.1f} MB")
    runs: dict[str, list[tuple[float, float, int]]] = {"DFReader_text": [], "trialkit decode": [],
                                                       "trialkit ingest": []}
    run_decode(path)  # warm: imports and numba's cached code
    for _ in range(a.repeat):
        runs["DFReader_text"].append(_timed(run_dfreader_text, path))
        runs["trialkit decode"].append(_timed(run_decode, path))
        runs["trialkit ingest"].append(_timed(run_ingest, path))
    ref = statistics.median(c for c, _, _ in runs["DFReader_text"])
    print(f"{'':18} {'messages':>9} {'CPU s':>8} {'wall s':>8} {'lines/s':>10} {'x DFReader':>10}")
    for name, rs in runs.items():
        cpu = statistics.median(c for c, _, _ in rs)
        wall = statistics.median(w for _, w, _ in rs)
        print(f"{name:18} {rs[0][2]:>9} {cpu:>8.3f} {wall:>8.3f} {nlines / cpu:>10.0f} {ref / cpu:>10.1f}")


if __name__ == "__main__":
    main()
