"""Text DataFlash logs (``.log``) written from binary ones, message by message as pymavlink's
DFReader reads them, in the form Mission Planner writes: ``<NAME>, <v1>, <v2>, ...``.

Values: integers as decimal; float32 fields (``f``, ``g``) with 7 significant digits and doubles
(``d`` and the scaled ``c C e E L``, already multiplied by DFReader) with 15, as .NET's ``G7`` /
``G15`` give them; strings as they are; ``a`` (int16[32]) as 32 integers separated by spaces;
``FILE.Data`` (raw bytes) as hex.

Run ``python tests/data/gen_dataflash_text.py`` to (re)write the committed fixtures
``tests/data/df_small.log`` and ``tests/data/df_old_nogps.log`` (from the ``.bin`` of the same
name) and ``tests/data/df_text_damaged.log`` (``DAMAGE`` holds what was injected);
``generate_benchmark(path, n_lines)`` writes a text log of about ``n_lines`` lines.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

from pymavlink import DFReader

HERE = Path(__file__).resolve().parent
FIXTURES = ("df_small", "df_old_nogps")


def _value(m: Any, i: int, ch: str) -> str:
    v = getattr(m, m.fmt.columns[i])
    if ch == "a":
        return " ".join(str(int(x)) for x in v)
    if isinstance(v, bytes):
        return v.hex()
    if ch in "fg":
        return f"{v:.7g}"
    if ch in "dcCeEL":
        return f"{v:.15g}"
    return str(v)


def text_lines(bin_path: str | Path) -> Iterator[str]:
    """The lines (without line ends) of the text form of a binary DataFlash log."""
    r = DFReader.DFReader_binary(str(bin_path))
    while True:
        m = r.recv_match()
        if m is None:
            return
        fm = m.fmt
        vals = [_value(m, i, ch) for i, ch in enumerate(fm.format) if i < len(fm.columns)]
        yield ", ".join([fm.name, *vals])


def to_text(bin_path: str | Path, out: str | Path) -> int:
    """Write the text form of ``bin_path`` to ``out``; returns the number of lines."""
    n = 0
    with open(out, "w", encoding="utf-8", newline="\n") as f:
        for line in text_lines(bin_path):
            f.write(line + "\n")
            n += 1
    return n


DAMAGE: dict[str, int] = {}
"""df_text_damaged.log: lines dropped per (type, reason) and garbage bytes (``"garbage"``)."""


def damaged(clean: str) -> str:
    """df_small.log with one damage of each kind at fixed places (filled into ``DAMAGE``)."""
    lines = clean.split("\n")
    out = []
    imu = 0
    for ln in lines:
        if ln.startswith("IMU, "):
            imu += 1
            if imu == 10:  # a field missing
                out.append(ln.rsplit(", ", 1)[0])
                continue
            if imu == 20:  # a number garbled
                parts = ln.split(", ")
                parts[3] = "0.1x5"
                out.append(", ".join(parts))
                continue
            if imu == 30:  # a type no FMT defines, then plain garbage, then the intact line
                out += ["ZZZ, 1, 2, 3", "#### not a record ####", ln]
                continue
            if imu == 40:  # an integer out of its type's range (I is uint8)
                parts = ln.split(", ")
                parts[2] = "300"
                out.append(", ".join(parts))
                continue
        out.append(ln)
    DAMAGE.clear()
    DAMAGE.update({"IMU/bad_line": 3, "UNKNOWN_ZZZ/unknown_type": 1,
                   "garbage": len("#### not a record ####") + 1})
    return "\n".join(out)


def write_fixtures(folder: Path = HERE) -> list[Path]:
    paths = []
    for stem in FIXTURES:
        p = folder / f"{stem}.log"
        to_text(folder / f"{stem}.bin", p)
        paths.append(p)
    p = folder / "df_text_damaged.log"
    p.write_text(damaged((folder / "df_small.log").read_text(encoding="utf-8")), encoding="utf-8")
    paths.append(p)
    return paths


def generate_benchmark(path: str | Path, n_lines: int = 100_000, seed: int = 1) -> int:
    """A text log of about ``n_lines`` lines (the binary benchmark log's mix: IMU 100 Hz, ATT
    50 Hz, BARO 10 Hz, GPS 5 Hz); returns the number of lines."""
    import tempfile

    import gen_dataflash

    with tempfile.TemporaryDirectory() as d:
        b = Path(d) / "bench.bin"
        gen_dataflash.generate_benchmark(b, n_lines, seed=seed)
        return to_text(b, path)


if __name__ == "__main__":
    for p in write_fixtures():
        print(p, p.stat().st_size)
