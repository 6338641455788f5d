"""DataFlash .bin ingest: trialkit vs pymavlink DFReader, side by side in one run.

Generates ``benchmarks/work/bench_<N>.bin`` (IMU 100 Hz, ATT 50 Hz, BARO 10 Hz, GPS 5 Hz with
GWk/GMS, PARM and MSG; ArduPilot 4.x layouts with FMTU/UNIT/MULT) with ``tests/data/gen_dataflash``,
then alternates, ``--repeat`` times each:

* **DFReader**: ``mavutil.mavlink_connection(path)`` (a ``DFReader_binary``, Cython index) and a
  ``recv_match()`` loop until None: pymavlink's fastest documented way to read every message;
* **trialkit**: ``trialkit.ingest([path], out)`` end to end: detection, sha256, decoding and
  writing every stream to Parquet (zstd) plus ``trial.json``;
* **trialkit decode only**: the reader into a sink that drops the rows (what the reader itself
  costs; the rest of "ingest" is the store's sha256 and Parquet writing).

Both run in this process, timed as process CPU seconds (user+sys, ``time.process_time``) and wall
seconds; the machine is shared, so CPU time is the fairer figure (see benchmarks/RESULTS.md). The
first trialkit run also loads numba's cached machine code and is reported apart ("cold").
After the timings, every value of every stream is compared with DFReader's (the ``--verify`` pass,
on by default) and peak RSS of a separate ``trialkit ingest`` process is measured.

Usage::

    .venv/bin/python benchmarks/bench_dataflash.py [--messages 1000000] [--repeat 3] [--no-verify]
        [--big-gb 2]
"""

from __future__ import annotations

import argparse
import gc
import json
import math
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT / "tests" / "data"))

import gen_dataflash  # noqa: E402


def run_dfreader(path: Path) -> int:
    from pymavlink import mavutil

    m = mavutil.mavlink_connection(str(path))
    n = 0
    while m.recv_match() is not None:
        n += 1
    m.close()
    return n


def run_trialkit(path: Path, out: Path) -> int:
    import trialkit

    if out.exists():
        shutil.rmtree(out)
    tr = trialkit.ingest([path], out, format="dataflash")
    return sum(e["kept"] for e in tr.manifest["ledger"][path.stem]["messages"].values())


class _NullSink:
    """Takes the reader's output and drops it: times the reader alone (no sha256, no Parquet)."""

    time_base = "source"

    def __init__(self) -> None:
        self.rows = 0

    def append(self, stream: str, table: dict, units: dict, **_: object) -> None:
        self.rows += len(table["t"])

    def count(self, *a: object, **k: object) -> None:
        pass

    def skipped(self, *a: object) -> None:
        pass

    def note(self, *a: object) -> None:
        pass


def run_decode_only(path: Path) -> int:
    from trialkit.io.dataflash import decode_file

    sink = _NullSink()
    decode_file(path, sink)  # type: ignore[arg-type]
    return sink.rows


def timed(fn, *args) -> tuple[float, float, int]:
    gc.collect()
    c0, w0 = time.process_time(), time.perf_counter()
    n = fn(*args)
    return time.process_time() - c0, time.perf_counter() - w0, n


def verify(path: Path, out: Path) -> str:
    """Every row and value of every stream equal to DFReader's (t included), streamed."""
    from pymavlink import DFReader

    from trialkit.store import open_trial
    from trialkit.testing import dfreader_messages

    tr = open_trial(out)
    cols: dict[str, dict[str, list]] = {}
    idx: dict[str, int] = {}
    r = DFReader.DFReader_binary(str(path))
    n = 0
    for name, m, first in dfreader_messages(r):
        if first:
            df = tr.stream(f"{path.stem}/{name}")
            cols[name] = {c: df[c].tolist() for c in df.columns}
            idx[name] = 0
        i = idx[name]
        c = cols[name]
        assert c["t"][i] == m._timestamp, (name, i, "t")
        for f in m.fmt.columns:
            a, b = c[f][i], getattr(m, f)
            assert a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b)), (
                name,
                i,
                f,
            )
        idx[name] = i + 1
        n += 1
    for name, c in cols.items():
        assert idx[name] == len(c["t"]), (name, idx[name], len(c["t"]))
    return f"EXACT MATCH: {len(cols)} types, {n} messages, every field and t"


def make_big(src: Path, dst: Path, min_bytes: int) -> int:
    """A log of at least ``min_bytes``: ``src``'s header once, then its data section repeated."""
    w = gen_dataflash.DataFlashWriter()
    gen_dataflash.standard_types(w)
    gen_dataflash._header(w, 1_000_000)
    head = w.getvalue()
    data = src.read_bytes()
    assert data.startswith(head)
    body = data[len(head):]
    k = max(1, -(-(min_bytes - len(head)) // len(body)))
    with open(dst, "wb") as f:
        f.write(head)
        for _ in range(k):
            f.write(body)
    return k


def fresh_ingest(path: Path, out: Path) -> tuple[float, float, float, dict]:
    """`trialkit ingest --json` in a new process: CPU s, wall s, peak RSS [MB], its JSON.

    The peak is the child's own ``VmHWM`` (polled from /proc until it exits): ``ru_maxrss`` would
    include this (large) benchmark process, which the child is a fork of until it execs.
    """
    shutil.rmtree(out, ignore_errors=True)
    cmd = [sys.executable, "-c", "import sys; from trialkit.cli import main; sys.exit(main())",
           "ingest", str(path), "--out", str(out), "--format", "dataflash", "--json"]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    with tempfile.TemporaryFile("w+") as so:
        proc = subprocess.Popen(cmd, stdout=so, stderr=subprocess.DEVNULL, cwd=ROOT)
        hwm = 0
        status = Path(f"/proc/{proc.pid}/status")
        while proc.poll() is None:
            try:
                for line in status.read_text().splitlines():
                    if line.startswith("VmHWM:"):
                        hwm = max(hwm, int(line.split()[1]))
            except (OSError, ValueError):
                pass
            time.sleep(0.02)
        wall = time.perf_counter() - t
        assert proc.returncode == 0, proc.returncode
        so.seek(0)
        doc = json.loads(so.read())
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return cpu, wall, hwm / 1024, doc


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--big-gb", type=float, default=0.0,
                    help="also ingest a log of at least this size [GB] in a fresh process "
                         "(peak RSS); e.g. 2")
    a = ap.parse_args()
    work = HERE / "work"
    work.mkdir(exist_ok=True)
    path = work / f"bench_{a.messages}.bin"
    if not path.exists():
        t = time.perf_counter()
        n = gen_dataflash.generate_benchmark(path, a.messages)
        print(
            f"generated {path} ({n} messages, {path.stat().st_size / 1e6:.1f} MB) "
            f"in {time.perf_counter() - t:.1f} s"
        )
    size = path.stat().st_size
    out = work / "bench_dataflash_trial"
    cold = timed(run_trialkit, path, out)
    res: dict[str, list[tuple[float, float, int]]] = {
        "DFReader recv_match": [],
        "trialkit ingest": [],
    }
    res["trialkit decode only"] = []
    for _ in range(a.repeat):
        res["DFReader recv_match"].append(timed(run_dfreader, path))
        res["trialkit ingest"].append(timed(run_trialkit, path, out))
        res["trialkit decode only"].append(timed(run_decode_only, path))
    n_ref = res["DFReader recv_match"][0][2]
    n_tk = res["trialkit ingest"][0][2]
    assert n_ref == n_tk, (n_ref, n_tk)
    assert res["trialkit decode only"][0][2] == n_ref
    print(
        f"\ninput: {path.name}, {n_ref} messages, {size / 1e6:.1f} MB; medians of {a.repeat} "
        f"alternating runs, in-process"
    )
    print(
        f"{'peer / mode':<24} {'CPU s':>8} {'wall s':>8} {'msg/s (CPU)':>13} {'MB/s':>7} "
        f"{'x DFReader':>10}"
    )
    med = {
        k: (statistics.median(c for c, _, _ in v), statistics.median(w for _, w, _ in v))
        for k, v in res.items()
    }
    ref_cpu = med["DFReader recv_match"][0]
    for k, (c, w) in med.items():
        rate, mbs = n_ref / c, size / 1e6 / c
        print(f"{k:<24} {c:8.3f} {w:8.3f} {rate:13,.0f} {mbs:7.1f} {ref_cpu / c:10.1f}")
    print(
        f"{'trialkit cold (1st run)':<24} {cold[0]:8.3f} {cold[1]:8.3f} {n_ref / cold[0]:13,.0f} "
        f"{size / 1e6 / cold[0]:7.1f} {ref_cpu / cold[0]:10.1f}"
    )
    print("per-run CPU s:", json.dumps({k: [round(c, 3) for c, _, _ in v] for k, v in res.items()}))
    # a fresh `trialkit ingest` process (includes interpreter start, imports, numba cache load)
    cpu, wall, rss, _ = fresh_ingest(path, out)
    print(f"fresh process `trialkit ingest --json`: {cpu:.2f} CPU s, {wall:.2f} wall s, "
          f"peak RSS {rss:.0f} MB")
    if not a.no_verify:
        print(verify(path, out))
    if a.big_gb:
        big = work / f"bench_big_{a.big_gb:g}GB.bin"
        k = make_big(path, big, int(a.big_gb * 1e9))
        bout = work / "bench_dataflash_big_trial"
        cpu, wall, rss, doc = fresh_ingest(big, bout)
        kept = doc["ledger"][big.stem]["totals"]["kept"]
        print(f"big input {big.name}: {big.stat().st_size / 1e9:.2f} GB ({k} x the data section), "
              f"{kept} messages kept; fresh process {cpu:.1f} CPU s, {wall:.1f} wall s, "
              f"{kept / cpu:,.0f} msg/s (CPU), peak RSS {rss:.0f} MB")
        assert doc["ledger"][big.stem]["totals"]["dropped"] == {}
        shutil.rmtree(bout, ignore_errors=True)
        big.unlink()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
