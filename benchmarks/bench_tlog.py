"""Benchmark: MAVLink .tlog ingest, trialkit vs pymavlink's ``recv_match`` loop, side by side.

Generates (once, cached under ``benchmarks/work/``) a MAVLink 2 tlog with pymavlink's own encoder:
sysid 1 RAW_IMU 100 Hz and ATTITUDE 50 Hz, sysid 2 GLOBAL_POSITION_INT 5 Hz, both HEARTBEAT 1 Hz.
RAW_IMU's extension fields (``id``, ``temperature``) are zero in alternate 10 s blocks and
ATTITUDE's ``yawspeed`` is zero in alternate 7 s blocks, so MAVLink 2 trailing-zero truncation
gives several payload lengths per type.

Then, in one run, the tools alternating, ``--repeat`` times each (medians reported), each in a
fresh child process that times its own work with ``time.process_time`` (CPU [s]) and
``time.perf_counter`` (wall [s]):

* **pymavlink**: ``mavutil.mavlink_connection(f)`` + ``recv_match()`` until None (decode only, no
  tables);
* **trialkit ingest**: ``trialkit.ingest.ingest([f], out, format="mavlink")`` — sha256, decode with
  every CRC checked, Parquet streams (layout per column, see ``store.py``) and ``trial.json``,
  i.e. end to end into a Trial;
* **trialkit decode**: ``decode_blocks(f)`` alone (the compiled decoder, columns in memory);
* optionally **fasttlogparser** (C++/pybind11, PyPI sdist): ``parseTLog(f)`` into numpy columns,
  run by ``--fasttlogparser-python`` (an interpreter where it is installed; not a dependency).

Imports, numba's one-off cache load and one ingest of the 2 kB fixture ``tests/data/mav_v2.tlog``
(which loads the modules imported lazily on first use: the reader registry, pyarrow's Parquet
writer; ≈0.3–0.4 s CPU in all, paid once per process) are outside the timed work and reported
separately as whole-process CPU. The machine is shared: CPU time is the fairer
measure; wall ratios are printed too. After the runs the trial's values are checked against
pymavlink, every field of every message.

``--big GB`` instead builds a ≥GB tlog by tiling the 1 M file with shifted timestamps and reports
trialkit's peak RSS (``ru_maxrss`` of the child) ingesting it.

Usage::

    python benchmarks/bench_tlog.py                 # 1 M messages, 3 repeats
    python benchmarks/bench_tlog.py --messages 2000000 --repeat 5
    python benchmarks/bench_tlog.py --big 2.2       # memory run on a 2.2 GB tlog
    python benchmarks/bench_tlog.py --fasttlogparser-python /path/to/venv/bin/python
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
WORK = HERE / "work"
PY = sys.executable


def generate(path: Path, messages: int) -> None:
    """Write a MAVLink 2 tlog of ``messages`` messages with pymavlink's encoder (seeded)."""
    from pymavlink.dialects.v20 import ardupilotmega as mav2

    class _Sink:
        def write(self, b: bytes) -> None:  # pragma: no cover - never called (pack only)
            pass

    rng = np.random.default_rng(7)
    m1 = mav2.MAVLink(_Sink(), srcSystem=1, srcComponent=1)
    m2 = mav2.MAVLink(_Sink(), srcSystem=2, srcComponent=1)
    t0 = 1_760_000_000_000_000  # µs, UTC
    out = bytearray()
    n = 0
    tick = 0  # 10 ms ticks
    tmp = path.with_suffix(".part")
    with open(tmp, "wb") as f:
        while n < messages:
            us = t0 + tick * 10_000 + int(rng.integers(0, 900))
            tb = (tick * 10) & 0xFFFFFFFF
            msgs = []
            ext = (tick // 1000) % 2 == 0
            msgs.append(
                (
                    m1,
                    m1.raw_imu_encode(
                        tick * 10_000,
                        *rng.integers(-2000, 2000, 9).tolist(),
                        id=1 if ext else 0,
                        temperature=int(4500 + rng.integers(-50, 50)) if ext else 0,
                    ),
                )
            )
            if tick % 2 == 0:
                a = rng.normal(0, 0.1, 6).astype(np.float32).tolist()
                if (tick // 700) % 2:
                    a[5] = 0.0
                msgs.append((m1, m1.attitude_encode(tb, *a)))
            if tick % 20 == 0:
                msgs.append(
                    (
                        m2,
                        m2.global_position_int_encode(
                            tb,
                            int(472_000_000 + rng.integers(-1000, 1000)),
                            int(-1_220_000_000 + rng.integers(-1000, 1000)),
                            -20_000,
                            -20_000,
                            *rng.integers(-300, 300, 3).tolist(),
                            int(rng.integers(0, 36000)),
                        ),
                    )
                )
            if tick % 100 == 0:
                for mm in (m1, m2):
                    msgs.append((mm, mm.heartbeat_encode(12, 3, 81, 19, 4, 3)))
            for mm, msg in msgs:
                if n >= messages:
                    break
                out += us.to_bytes(8, "big")
                out += msg.pack(mm)
                n += 1
            tick += 1
            if len(out) > 1 << 22:
                f.write(out)
                out.clear()
        f.write(out)
    os.replace(tmp, path)


def tile(src: Path, dst: Path, gigabytes: float) -> None:
    """Build a ≥``gigabytes`` GB tlog by repeating ``src`` with timestamps shifted by its span."""
    sys.path.insert(0, str(HERE.parent))
    from trialkit.io.mavlink import _scan, load_dialect

    data = np.fromfile(src, dtype=np.uint8)
    d = load_dialect()
    off = np.empty(len(data) // 16 + 64, dtype=np.int64)
    ids = np.empty_like(off)
    kind = np.empty(len(off), dtype=np.int8)
    _, k = _scan(data, len(data), 0, len(data), d.crc_table, off, ids, kind, np.zeros(2, np.int64))
    off = off[:k]
    idx = off[:, None] + np.arange(8)[None, :]
    ts = data[idx].astype(np.uint64)
    usec = np.zeros(k, dtype=np.uint64)
    for b in range(8):
        usec = (usec << np.uint64(8)) | ts[:, b]
    span = int(usec.max() - usec.min()) + 10_000
    reps = math.ceil(gigabytes * 1e9 / len(data))
    tmp = dst.with_suffix(".part")
    with open(tmp, "wb") as f:
        for r in range(reps):
            u = usec + np.uint64(r * span)
            data[idx] = u.astype(">u8").view(np.uint8).reshape(-1, 8)
            data.tofile(f)
    os.replace(tmp, dst)


PYMAVLINK_CHILD = r"""
import sys, time
from pymavlink import mavutil
c0, w0 = time.process_time(), time.perf_counter()
m = mavutil.mavlink_connection(sys.argv[1], dialect="ardupilotmega", robust_parsing=True)
n = 0
while m.recv_match() is not None:
    n += 1
print(n, time.process_time() - c0, time.perf_counter() - w0, 0)
"""

FASTTLOG_CHILD = r"""
import sys, time
import fasttlogparser
c0, w0 = time.process_time(), time.perf_counter()
msgs, _ = fasttlogparser.parseTLog(sys.argv[1])
n = sum(len(next(iter(cols.values()))) for cols in msgs.values())
print(n, time.process_time() - c0, time.perf_counter() - w0, 0)
"""

TRIALKIT_CHILD = r"""
import sys, time, resource, shutil
from pathlib import Path
from trialkit.ingest import ingest
from trialkit.io.mavlink import decode_blocks
out = Path(sys.argv[2])
# one-off, per process: load the compiled kernels from numba's cache, and run one ingest of the
# 2 kB fixture so that the lazily imported modules (reader registry, pyarrow's Parquet writer)
# are loaded; all of it is counted in the "whole child process" figure, not in the timed work
list(decode_blocks("tests/data/mav_v2.tlog"))
ingest(["tests/data/mav_v2.tlog"], out.with_name(out.name + "_warm"), format="mavlink",
       overwrite=True)
shutil.rmtree(out.with_name(out.name + "_warm"), ignore_errors=True)
shutil.rmtree(out, ignore_errors=True)
if sys.argv[3] == "decode":
    c0, w0 = time.process_time(), time.perf_counter()
    n = sum(len(it[2]["usec"]) for it in decode_blocks(sys.argv[1]) if it[0] == "rows")
else:
    c0, w0 = time.process_time(), time.perf_counter()
    tr = ingest([sys.argv[1]], out, format="mavlink")
    n = next(iter(tr.manifest["ledger"].values()))["totals"]["kept"]
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
print(n, cpu, wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)
"""


def run_child(code: str, *args: str, python: str = PY) -> tuple[list[str], float, float, int]:
    """Run a Python child; (its stdout fields, child CPU [s], wall [s], child peak RSS [KiB])."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    w0 = time.perf_counter()
    p = subprocess.run([python, "-c", code, *args], capture_output=True, text=True,
                       cwd=HERE.parent)
    wall = time.perf_counter() - w0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        raise SystemExit(f"child failed:\n{p.stderr}")
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    return p.stdout.split(), cpu, wall, r1.ru_maxrss


def verify(path: Path, trial: Path) -> str:
    """Every field of every message equal to pymavlink's (run in a child to keep this one light)."""
    code = r"""
import sys, numpy as np
sys.path.insert(0, "tests")
from test_io_mavlink import compare_trial
print(compare_trial(sys.argv[1], sys.argv[2]))
"""
    p = subprocess.run(
        [PY, "-c", code, str(path), str(trial)], capture_output=True, text=True, cwd=HERE.parent
    )
    return p.stdout.strip() or p.stderr.strip().splitlines()[-1]


def main() -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--messages", type=int, default=1_000_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--big", type=float, default=0.0, help="memory run on a tlog of this many GB")
    ap.add_argument("--no-verify", action="store_true")
    ap.add_argument("--fasttlogparser-python", metavar="PYTHON",
                    help="an interpreter with fasttlogparser installed: time it too (optional)")
    a = ap.parse_args()
    WORK.mkdir(parents=True, exist_ok=True)
    src = WORK / f"bench_{a.messages}.tlog"
    if not src.exists():
        t = time.perf_counter()
        generate(src, a.messages)
        print(
            f"generated {src} ({src.stat().st_size / 1e6:.1f} MB) "
            f"in {time.perf_counter() - t:.0f} s"
        )
    out = WORK / "bench_trial"
    # warm the numba cache once (compilation is one-off, not part of a user's repeated ingests)
    run_child(TRIALKIT_CHILD, str(src), str(out), "decode")

    if a.big:
        big = WORK / f"bench_{a.big:g}GB.tlog"
        if not big.exists():
            tile(src, big, a.big)
        size = big.stat().st_size
        f, cpu, wall, _ = run_child(TRIALKIT_CHILD, str(big), str(out), "ingest")
        n = int(f[0])
        print(json.dumps({"input": big.name, "input_bytes": size, "messages_kept": n,
                          "ingest_cpu_s": float(f[1]), "ingest_wall_s": float(f[2]),
                          "msgs_per_s_cpu": n / float(f[1]), "child_cpu_s": cpu,
                          "child_wall_s": wall, "peak_rss_mb": int(f[3]) / 1024}, indent=1))
        shutil.rmtree(out, ignore_errors=True)
        return 0

    size = src.stat().st_size
    res: dict[str, dict[str, list[float]]] = {
        k: {"cpu": [], "wall": [], "pcpu": [], "pwall": [], "rss": []}
        for k in ("pymavlink", "ingest", "decode", "fasttlogparser")}
    tools = ["pymavlink", "ingest", "decode"]
    if a.fasttlogparser_python:
        tools.append("fasttlogparser")
    else:
        del res["fasttlogparser"]
    n_of: dict[str, int] = {}
    for _ in range(a.repeat):
        for k in tools:
            if k == "pymavlink":
                f, pcpu, pwall, _ = run_child(PYMAVLINK_CHILD, str(src))
            elif k == "fasttlogparser":
                f, pcpu, pwall, _ = run_child(FASTTLOG_CHILD, str(src),
                                              python=a.fasttlogparser_python)
            else:
                f, pcpu, pwall, _ = run_child(TRIALKIT_CHILD, str(src), str(out), k)
            n_of[k] = int(f[0])
            r = res[k]
            r["cpu"].append(float(f[1]))
            r["wall"].append(float(f[2]))
            r["pcpu"].append(pcpu)
            r["pwall"].append(pwall)
            r["rss"].append(int(f[3]) / 1024)
        if a.repeat > 1:
            print("  run:", {k: round(v["cpu"][-1], 3) for k, v in res.items()}, flush=True)
    if not a.no_verify:
        run_child(TRIALKIT_CHILD, str(src), str(out), "ingest")
    check = "not checked" if a.no_verify else verify(src, out)
    med = statistics.median
    pm = res["pymavlink"]
    print(f"\ninput: {src.name}, {n_of['pymavlink']} messages, {size / 1e6:.1f} MB; medians of "
          f"{a.repeat} runs, tools alternating")
    hdr = (f"{'what':<52}{'CPU s':>8}{'wall s':>8}{'msg/s (CPU)':>13}{'× pym. CPU':>12}"
           f"{'× pym. wall':>13}")
    print(hdr)
    rows = [("pymavlink mavlink_connection + recv_match loop", "pymavlink"),
            ("trialkit ingest() → Parquet + trial.json", "ingest"),
            ("trialkit decode only (decode_blocks, no Parquet)", "decode"),
            ("fasttlogparser.parseTLog (C++, numpy columns)", "fasttlogparser")]
    rows = [r for r in rows if r[1] in res]
    for label, k in rows:
        r = res[k]
        print(f"{label:<52}{med(r['cpu']):>8.3f}{med(r['wall']):>8.3f}"
              f"{n_of[k] / med(r['cpu']):>13,.0f}{med(pm['cpu']) / med(r['cpu']):>11.1f}×"
              f"{med(pm['wall']) / med(r['wall']):>12.1f}×")
    print("whole child process (imports, numba cache load, work), CPU s: "
          + ", ".join(f"{k} {med(v['pcpu']):.2f}" for k, v in res.items())
          + "; ratio pymavlink/trialkit-ingest "
          + f"{med(pm['pcpu']) / med(res['ingest']['pcpu']):.1f}×")
    print(f"wall ratio (work): {med(pm['wall']) / med(res['ingest']['wall']):.1f}× ingest, "
          f"{med(pm['wall']) / med(res['decode']['wall']):.1f}× decode")
    print(f"trialkit ingest peak RSS: {med(res['ingest']['rss']):.0f} MB; "
          f"values vs pymavlink: {check}")
    shutil.rmtree(out, ignore_errors=True)
    return 0 if len({n_of[k] for k in n_of}) == 1 else 1


if __name__ == "__main__":
    raise SystemExit(main())
