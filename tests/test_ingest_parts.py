"""A source read from several files (a day of hourly logs): one set of streams, every part listed."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner
from pymavlink import mavutil

from trialkit import ingest
from trialkit.cli import main
from trialkit.errors import DataWarning, InputError
from trialkit.store import sha256_file

DATA = Path(__file__).parent / "data"


def _split_tlog(src: Path, out: Path) -> tuple[Path, Path]:
    """Cut a tlog in two at a record boundary near its middle (boundaries from pymavlink)."""
    conn = mavutil.mavlink_connection(str(src), dialect="ardupilotmega")
    offsets = []
    while conn.recv_msg() is not None:
        offsets.append(conn.f.tell())
    raw = src.read_bytes()
    cut = offsets[len(offsets) // 2]
    a, b = out / "part1.tlog", out / "part2.tlog"
    a.write_bytes(raw[:cut])
    b.write_bytes(raw[cut:])
    return a, b


def test_parts_of_one_source_equal_the_whole_file(tmp_path):
    a, b = _split_tlog(DATA / "mav_v2.tlog", tmp_path)
    whole = ingest([DATA / "mav_v2.tlog"], tmp_path / "whole", name="glider")
    parts = ingest([a, b], tmp_path / "parts", name="glider")
    assert parts.streams == whole.streams
    for k in whole.streams:
        dw, dp = whole.stream(k), parts.stream(k)
        assert len(dp) == len(dw) and list(dp.columns) == list(dw.columns), k
        for c in dw.columns:
            np.testing.assert_array_equal(dp[c].to_numpy(), dw[c].to_numpy(), err_msg=f"{k}:{c}")
        assert parts.info(k)["monotonic"]
    srcs = parts.manifest["sources"]
    assert [(s["name"], s["part"]) for s in srcs] == [("glider", 1), ("glider", 2)]
    assert [s["sha256"] for s in srcs] == [sha256_file(a), sha256_file(b)]
    led_w, led_p = whole.manifest["ledger"]["glider"], parts.manifest["ledger"]["glider"]
    assert led_p["totals"] == led_w["totals"] and led_p["messages"] == led_w["messages"]
    assert sum(p["kept"] for p in led_p["parts"]) == led_w["totals"]["kept"]


def test_parts_from_the_cli_one_name_and_out_of_order_warned(tmp_path):
    a, b = _split_tlog(DATA / "mav_v2.tlog", tmp_path)
    r = CliRunner().invoke(main, ["ingest", str(a), str(b), "--name", "glider", "--out",
                                  str(tmp_path / "t"), "--json"])
    assert r.exit_code == 0, r.output
    assert [s["part"] for s in json.loads(r.stdout)["sources"]] == [1, 2]
    with pytest.warns(DataWarning, match="out of time order"):
        ingest([b, a], tmp_path / "rev", name="glider")


def test_parts_must_share_format_time_base_and_columns(tmp_path):
    with pytest.raises(InputError, match="one source is one format"):
        ingest([DATA / "mav_v2.tlog", DATA / "csv_units.csv"], tmp_path / "x", name="s")
    iso = tmp_path / "iso.csv"
    iso.write_text("time,z [m]\n2024-05-01T12:00:00Z,1.0\n2024-05-01T12:00:01Z,2.0\n")
    rel = tmp_path / "rel.csv"
    rel.write_text("t,z [m]\n0.0,1.0\n1.0,2.0\n")
    with pytest.raises(InputError, match="time base"):
        ingest([iso, rel], tmp_path / "y", name="s")
    other = tmp_path / "other.csv"
    other.write_text("time,w [m]\n2024-05-01T12:00:02Z,1.0\n2024-05-01T12:00:03Z,2.0\n")
    r = CliRunner().invoke(main, ["ingest", str(iso), str(other), "--name", "s", "--out",
                                  str(tmp_path / "z")])
    assert r.exit_code == 1 and len(r.stderr.strip().splitlines()) == 1
    assert "other.csv" in r.stderr and "same columns" in r.stderr
    assert not (tmp_path / "z").exists()
    # without an explicit shared name, two files of one stem are still refused
    (tmp_path / "d").mkdir()
    (tmp_path / "d" / "iso.csv").write_text(iso.read_text())
    with pytest.raises(InputError, match="share the source name"):
        ingest([iso, tmp_path / "d" / "iso.csv"], tmp_path / "w")
