"""MCAP reader against the mcap library and its decoders (mcap-ros2-support, mcap-protobuf-support,
json), on the generated fixtures and on every real file in ../shared/data/mcap."""

from __future__ import annotations

import json
import math
import re
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq
import pytest
from conftest import SHARED_DATA
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from mcap.reader import NonSeekingReader, make_reader
from mcap_protobuf.decoder import DecoderFactory as PbDecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory

from trialkit.errors import InputError
from trialkit.io import mcap as tk_mcap
from trialkit.io.mcap import McapReader
from trialkit.io.mcap import reader as mcap_reader
from trialkit.io.mcap import ros2 as mcap_ros2
from trialkit.store import TrialWriter, open_trial

DATA = Path(__file__).parent / "data"
READER = McapReader()
FIXTURES = sorted(DATA.glob("mcap_*.mcap"))
REAL = sorted((SHARED_DATA / "mcap").glob("*/*.mcap")) if (SHARED_DATA / "mcap").exists() else []
HEAD = ("t", "log_time", "publish_time", "sequence")


# -- reference: the mcap library and its decoders ----------------------------------------------
def reference(path: Path, streaming: bool = False) -> dict[str, list[tuple[int, int, int, Any]]]:
    """topic → [(log_time, publish_time, sequence, decoded)] in file order, by the mcap library."""
    ros2, pb = Ros2DecoderFactory(), PbDecoderFactory()
    out: dict[str, list] = {}
    with open(path, "rb") as f:
        reader = NonSeekingReader(f) if streaming else make_reader(f)
        it = reader.iter_messages(log_time_order=False) if not streaming else reader.iter_messages()
        try:
            for schema, channel, msg in it:
                enc = channel.message_encoding
                if enc == "json":
                    obj = json.loads(msg.data)
                elif enc == "cdr":
                    obj = ros2.decoder_for(enc, schema)(msg.data)
                elif enc == "protobuf":
                    obj = pb.decoder_for(enc, schema)(msg.data)
                else:
                    obj = msg.data
                out.setdefault(channel.topic.lstrip("/"), []).append(
                    (msg.log_time, msg.publish_time, msg.sequence, obj)
                )
        except Exception:
            if not streaming:
                raise
    return out


def resolve(obj: Any, column: str) -> Any:
    """The value a flattened column name designates in a decoded message (the naming contract)."""
    for part in column.split("."):
        if obj is None:  # a JSON key absent from this message: the column holds null
            return None
        if isinstance(obj, dict):
            obj = obj.get(part[:-1] if part not in obj and part.endswith("_") else part)
            continue
        if hasattr(obj, part) and not (part.endswith("_") and part[:-1] in HEAD):
            obj = getattr(obj, part)
            continue
        if part.endswith("_") and hasattr(obj, part[:-1]):
            obj = getattr(obj, part[:-1])
            continue
        m = re.fullmatch(r"(.*)_(\d+)", part)
        assert m and hasattr(obj, m.group(1)), f"column {column!r} does not resolve"
        obj = getattr(obj, m.group(1))[int(m.group(2))]
    return obj


def plain(o: Any) -> Any:
    """A decoded value as plain JSON-like data (for comparing JSON text columns)."""
    if hasattr(o, "DESCRIPTOR"):
        from google.protobuf.json_format import MessageToDict

        return MessageToDict(o)
    if isinstance(o, bytes | bytearray):
        return list(o)
    if isinstance(o, list | tuple) or (
        hasattr(o, "__getitem__") and hasattr(o, "__len__") and not isinstance(o, str | dict)
    ):
        # index, not iterate: upb's repeated containers have no __iter__
        return [plain(o[i]) for i in range(len(o))]
    if hasattr(o, "__slots__"):
        return {k: plain(getattr(o, k)) for k in o.__slots__}
    return o


def comparable(a: Any, b: Any) -> tuple[Any, Any]:
    """Bring a stored value (a) and a decoded value (b) to one form for comparison."""
    if isinstance(a, np.ndarray):
        a = a.tolist()
    if isinstance(b, bytes | bytearray) or isinstance(b, str) or b is None:
        return a, b
    if isinstance(a, str):  # JSON text column: sequences of messages, repeated messages, mixed JSON
        return json.loads(a), plain(b)
    if hasattr(b, "__len__") and not isinstance(b, dict):
        return a, plain(b)
    if isinstance(a, float) and isinstance(b, int) and not isinstance(b, bool):
        return a, float(b)  # JSON numbers widened to float64 where a column mixes int and float
    return a, b


def same(a: Any, b: Any) -> bool:
    if isinstance(a, float) and isinstance(b, float):
        return (math.isnan(a) and math.isnan(b)) or a == b
    if isinstance(a, list) and isinstance(b, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def ingest(path: Path, tmp: Path, name: str = "src"):
    out = tmp / f"trial_{name}"
    with TrialWriter(out, overwrite=True) as w:
        sink = w.source(name, path, "mcap")
        READER.read(path, sink)
    return open_trial(out)


def assert_matches_reference(path: Path, tmp: Path, streaming: bool = False) -> dict:
    ref = reference(path, streaming=streaming)
    trial = ingest(path, tmp)
    led = trial.manifest["ledger"]["src"]["messages"]
    keys = {k.split("/", 1)[1] for k in trial.manifest["streams"]}
    assert keys == set(ref), (keys, set(ref))
    for topic, msgs in ref.items():
        df = trial[f"src/{topic}"]
        assert len(df) == len(msgs) == led[topic]["kept"] == led[topic]["seen"]
        assert df["log_time"].tolist() == [m[0] for m in msgs]
        assert df["publish_time"].tolist() == [m[1] for m in msgs]
        assert df["sequence"].tolist() == [m[2] for m in msgs]
        assert df["t"].tolist() == [m[0] * 1e-9 for m in msgs]
        table = pq.read_table(trial.path / trial.manifest["streams"][f"src/{topic}"]["path"])
        for col in df.columns:
            if col in HEAD:
                continue
            mine = table.column(col).to_pylist()
            if isinstance(msgs[0][3], bytes | bytearray) and col == "data":
                theirs = [m[3] for m in msgs]
            else:
                theirs = [resolve(m[3], col) for m in msgs]
            for i, (a, b) in enumerate(zip(mine, theirs, strict=True)):
                a, b = comparable(a, b)
                assert same(a, b), f"{path.name} {topic} row {i} column {col!r}: {a!r} != {b!r}"
        # every decoded top-level field is represented by some column
        first = msgs[0][3]
        if hasattr(first, "__slots__"):
            fields = first.__slots__
        elif isinstance(first, dict):
            fields = list(first)
        elif hasattr(first, "DESCRIPTOR"):
            fields = [f.name for f in first.DESCRIPTOR.fields]
        else:
            fields = ["data"]
        cols = [c for c in df.columns if c not in HEAD]
        for fname in fields:
            v = plain(resolve(first, fname)) if not isinstance(first, bytes) else first
            if v == {} or (isinstance(v, list) and v and all(x == {} for x in v)):
                continue  # messages without fields carry no data (ROS 2 pads them with one byte)
            assert any(
                c == fname or c == fname + "_" or c.startswith((fname + ".", fname + "_")) for c in cols
            ), f"{topic}: field {fname} missing"
    return {"trial": trial, "ref": ref}


# -- fixtures and real files -------------------------------------------------------------------
@pytest.mark.parametrize("path", [p for p in FIXTURES if "truncated" not in p.name], ids=lambda p: p.name)
def test_fixture_matches_library(path, tmp_path):
    assert_matches_reference(path, tmp_path)


@pytest.mark.realdata
@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_real_file_matches_library(path, tmp_path):
    assert_matches_reference(path, tmp_path)


def test_real_files_present_or_skipped():
    if not REAL:
        pytest.skip("shared data not available")
    assert any("vn100" in str(p) for p in REAL)


def test_vn100_nested_custom_message(tmp_path):
    f = SHARED_DATA / "mcap" / "rhoque1234_vn100_going_in_circles1" / "going_in_circles1_0.mcap"
    if not f.exists():
        pytest.skip("shared data not available")
    trial = ingest(f, tmp_path, name="towed_body")
    assert trial.manifest["streams"]["towed_body/imu"]["time_base"] == "utc"
    u = trial.units("towed_body/imu")
    assert u["imu.linear_acceleration.x"] == "m/s^2" and u["imu.angular_velocity.z"] == "rad/s"
    assert u["mag_field.magnetic_field.y"] == "T" and u["imu.orientation.w"] == "1"
    assert u["header.stamp.sec"] == "s" and u["raw"] == ""
    df = trial["towed_body/imu"]
    assert len(df) == 2983
    assert df["raw"].iloc[0].startswith("$VNYMR")
    assert -10.6 < df["imu.linear_acceleration.z"].mean() < -10.0
    assert "imu.orientation_covariance_8" in df.columns


def test_ros2_imu_units_and_layout(tmp_path):
    trial = ingest(DATA / "mcap_ros2.mcap", tmp_path, name="towed_body")
    assert "towed_body/towed/imu" in trial.manifest["streams"]
    u = trial.units("towed_body/towed/imu")
    assert u["linear_acceleration.x"] == "m/s^2" and u["angular_velocity.y"] == "rad/s"
    assert u["orientation.x"] == "1" and u["orientation_covariance_0"] == "rad^2"
    assert u["log_time"] == "ns" and u["t"] == "s"
    df = trial["towed_body/towed/imu"]
    assert df.columns[:4].tolist() == ["t", "log_time", "publish_time", "sequence"]
    assert df["header.frame_id"].iloc[0] == "towed_imu"
    assert str(df["header.stamp.sec"].dtype) == "uint32"  # as mcap-ros2-support decodes Time
    st_ = trial["towed_body/towed/status"]
    assert st_["blob"].iloc[3] == bytes(range(3))
    assert st_["values"].iloc[4].tolist() == [4.0, 4.5, 5.0, 5.5]
    ev = trial["towed_body/towed/events"]
    assert json.loads(ev["points"].iloc[2]) == [
        {"x": 0.0, "y": 2.0, "z": -1.0},
        {"x": 1.0, "y": 2.0, "z": -1.0},
    ]


def test_json_schema_evolution_across_blocks(tmp_path, monkeypatch):
    monkeypatch.setattr(mcap_reader, "FLUSH_ROWS", 16)
    res = assert_matches_reference(DATA / "mcap_json.mcap", tmp_path)
    df = res["trial"]["src/glider/nav"]
    assert df["extra.note"].isna().sum() == 40 and df["extra.note"].iloc[-1] == "n79"
    assert df["pos.fix.q"].tolist()[:4] == [0, 1, 2, 0]
    assert "t_" in df.columns  # a message key colliding with the time column


def test_unchunked_and_nosummary_stream(tmp_path):
    a = ingest(DATA / "mcap_nosummary.mcap", tmp_path, name="a")
    b = ingest(DATA / "mcap_ros2.mcap", tmp_path, name="b")
    assert a["a/towed/imu"].equals(b["b/towed/imu"])
    assert_matches_reference(DATA / "mcap_nosummary.mcap", tmp_path, streaming=True)


def test_truncated_file_recovers_intact_messages(tmp_path):
    sys.path.insert(0, str(DATA))
    import gen_mcap

    full = tmp_path / "full.mcap"
    cut = tmp_path / "cut.mcap"
    gen_mcap.write_truncated(cut, full=full)
    assert cut.read_bytes() == (DATA / "mcap_truncated.mcap").read_bytes()
    whole = reference(full)
    streamed = reference(cut, streaming=True)  # what the library gets before it fails
    trial = ingest(cut, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert led["bytes_skipped"].get("truncated", 0) > 0
    for topic, msgs in streamed.items():
        df = trial[f"src/{topic}"]
        assert len(df) >= len(msgs)  # at least what the library gets, plus the cut chunk's intact part
        n = len(df)
        assert df["log_time"].tolist() == [m[0] for m in whole[topic][:n]]
        assert df["sequence"].tolist() == [m[2] for m in whole[topic][:n]]
    rec = [n for n in trial.manifest["sources"][0]["notes"] if "recovered" in n]
    assert rec and int(re.search(r"(\d+) complete", rec[0]).group(1)) > 0
    total = sum(len(trial[k]) for k in trial.manifest["streams"])
    assert total > sum(len(v) for v in streamed.values())


def test_corrupt_chunk_costs_that_chunk_only(tmp_path):
    data = bytearray((DATA / "mcap_ros2.mcap").read_bytes())
    # find the chunks and damage the compressed bytes of the second one
    chunks, pos = [], 8
    while pos < len(data) - 8:
        op, ln = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if op == 0x06:
            chunks.append((pos, ln))
        if op == 0x02:
            break
        pos += 9 + ln
    start, ln = chunks[1]
    mid = start + 9 + ln // 2
    data[mid : mid + 16] = b"\xff" * 16
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    full = reference(DATA / "mcap_ros2.mcap")
    trial = ingest(bad, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert led["bytes_skipped"].get("corrupt_chunk") == ln + 9
    lost = sum(e["dropped"].get("corrupt_chunk", 0) for e in led["messages"].values())
    assert lost > 0
    for topic, msgs in full.items():
        e = led["messages"][topic]
        assert e["seen"] == len(msgs)  # the message index told how many the chunk held
        assert e["kept"] + e["dropped"].get("corrupt_chunk", 0) == len(msgs)
        df = trial[f"src/{topic}"]
        ref_seq = {m[2] for m in msgs}
        assert set(df["sequence"].tolist()) <= ref_seq


def test_garbage_between_records_resyncs(tmp_path):
    data = (DATA / "mcap_unchunked.mcap").read_bytes()
    ref = reference(DATA / "mcap_unchunked.mcap")
    # insert junk after the 10th top-level record
    pos, k = 8, 0
    while k < 10:
        pos += 9 + int.from_bytes(data[pos + 1 : pos + 9], "little")
        k += 1
    junk = b"\x00\x13junk" * 7
    bad = tmp_path / "junk.mcap"
    bad.write_bytes(data[:pos] + junk + data[pos:])
    trial = ingest(bad, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert led["bytes_skipped"] == {"garbage": len(junk)}
    for topic, msgs in ref.items():
        assert len(trial[f"src/{topic}"]) == len(msgs)


def test_sniff_and_wrong_format(tmp_path):
    ok, _ = READER.sniff((DATA / "mcap_json.mcap").read_bytes()[:65536], DATA / "mcap_json.mcap")
    assert ok
    ok, why = READER.sniff(b"t,a\n1,2\n", Path("x.mcap"))
    assert not ok and "magic" in why
    p = tmp_path / "not.mcap"
    p.write_bytes(b"hello world, not mcap")
    with pytest.raises(InputError, match="offset 0"):
        ingest(p, tmp_path)


_BASE = (DATA / "mcap_ros2_lz4.mcap").read_bytes()
_BASE2 = (DATA / "mcap_unchunked.mcap").read_bytes()


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    which=st.booleans(),
    cut=st.integers(8, max(len(_BASE), len(_BASE2))),
    junk=st.binary(max_size=64),
    at=st.integers(8, max(len(_BASE), len(_BASE2))),
)
def test_random_damage_never_crashes(tmp_path, which, cut, junk, at):
    base = _BASE if which else _BASE2
    cut, at = min(cut, len(base)), min(at, len(base))
    data = base[:at] + junk + base[at:cut] if at < cut else base[:cut] + junk
    p = tmp_path / "fuzz.mcap"
    p.write_bytes(data)
    try:
        trial = ingest(p, tmp_path, name="fz")
    except InputError as e:  # nothing readable at all: one clear error naming the file
        assert str(p) in str(e) and "\n" not in str(e)
        return
    led = trial.manifest["ledger"]["fz"]
    for key, e in led["messages"].items():
        assert e["kept"] <= e["seen"]
        if key in ("towed/imu", "imu") and e["kept"] > 0:  # nothing kept: no stream to read
            df = trial[f"fz/{key}"]
            # rows kept are true messages: sequence numbers are distinct and increasing
            s = df["sequence"].to_numpy()
            assert len(s) == len(np.unique(s))


def test_fixed_and_string_layouts_take_the_vectorised_path(tmp_path, monkeypatch):
    """Imu (fixed layout after its frame_id) and the custom Status message (strings, sequences,
    fixed arrays) never reach the reference decoder; only the message holding a sequence of
    messages does."""
    used: dict[str, int] = {}
    orig = mcap_ros2.Ros2Layout.decode_reference

    def spy(self, datas):
        used[self.leaves[0].name] = used.get(self.leaves[0].name, 0) + len(datas)
        return orig(self, datas)

    monkeypatch.setattr(mcap_ros2.Ros2Layout, "decode_reference", spy)
    ingest(DATA / "mcap_ros2.mcap", tmp_path)
    assert used == {"points": 20}
    if REAL:
        used.clear()
        for p in REAL:
            ingest(p, tmp_path, name=p.stem)
        assert used == {}


def test_invalid_utf8_string_costs_one_message(tmp_path):
    data = bytearray((DATA / "mcap_unchunked.mcap").read_bytes())
    i = data.find(b"towed_imu")
    data[i] = 0xFF  # the first Imu frame_id is no longer UTF-8: the decoder rejects that message
    p = tmp_path / "utf8.mcap"
    p.write_bytes(bytes(data))
    trial = ingest(p, tmp_path)
    e = trial.manifest["ledger"]["src"]["messages"]["imu"]
    assert e == {"seen": 40, "kept": 39, "dropped": {"undecodable": 1}}


def test_every_ros2_unit_converts():
    from trialkit import units

    for table in tk_mcap.ROS2_UNITS.values():
        for u in table.values():
            assert units.is_known(u), u


@pytest.mark.parametrize("length", [2**64 - 16, 2**63 + 5, 2**40])
def test_absurd_record_length_is_counted_not_fatal(tmp_path, length):
    base = (DATA / "mcap_unchunked.mcap").read_bytes()
    pos = 8 + 9 + int.from_bytes(base[9:17], "little")  # after the header record
    rec = bytes([0x05]) + length.to_bytes(8, "little") + b"\x01\x00" + bytes(40)
    p = tmp_path / "huge.mcap"
    p.write_bytes(base[:pos] + rec + base[pos:])
    trial = ingest(p, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert sum(led["bytes_skipped"].values()) >= len(rec)
    assert led["messages"]["imu"]["kept"] == 40  # every intact message after it still comes through


def test_big_endian_cdr_goes_through_the_reference_decoder(tmp_path):
    import struct

    from mcap.writer import Writer

    def payload(i: int, big: bool) -> bytes:
        e = ">" if big else "<"
        s = f"m{i}".encode() + b"\0"
        body = struct.pack(e + "d", 0.5 * i) + struct.pack(e + "i", -i) + struct.pack(e + "I", len(s)) + s
        return (b"\x00\x00" if big else b"\x00\x01") + b"\x00\x00" + body

    p = tmp_path / "be.mcap"
    with open(p, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema("trialkit_test/msg/Be", "ros2msg", b"float64 x\nint32 y\nstring s\n")
        cid = w.register_channel("/be", "cdr", sid)
        for i in range(12):
            w.add_message(
                cid, log_time=T0_NS + i, data=payload(i, big=i % 3 == 0), publish_time=T0_NS + i, sequence=i
            )
        w.finish()
    res = assert_matches_reference(p, tmp_path)
    df = res["trial"]["src/be"]
    assert df["x"].tolist() == [0.5 * i for i in range(12)] and df["s"].iloc[3] == "m3"


T0_NS = 1_700_000_000_000_000_000


def test_summary_statistics_count_what_the_damage_hid(tmp_path):
    """A corrupt chunk whose message indexes are gone too: the summary's per-channel counts still
    tell how many messages are missing."""
    data = bytearray((DATA / "mcap_ros2.mcap").read_bytes())
    recs, pos = [], 8
    while pos < len(data) - 8:
        op, ln = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        recs.append((pos, op, ln))
        if op == 0x02:
            break
        pos += 9 + ln
    k = [i for i, r in enumerate(recs) if r[1] == 0x06][1]
    start, _, ln = recs[k]
    data[start + 9 + ln // 2 : start + 9 + ln // 2 + 16] = b"\xff" * 16
    j = k + 1
    while recs[j][1] == 0x07:  # wipe the message indexes that follow the chunk
        p0, _, l0 = recs[j]
        data[p0 : p0 + 9 + l0] = b"\x00" * (9 + l0)
        j += 1
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    full = reference(DATA / "mcap_ros2.mcap")
    trial = ingest(bad, tmp_path)
    led = trial.manifest["ledger"]["src"]["messages"]
    assert sum(e["dropped"].get("missing", 0) for e in led.values()) > 0
    for topic, msgs in full.items():
        e = led[topic]
        assert e["seen"] == len(msgs) and e["kept"] + sum(e["dropped"].values()) == len(msgs)


def test_magic_without_records_is_an_error(tmp_path):
    p = tmp_path / "magic.mcap"
    p.write_bytes(b"\x89MCAP0\r\n" + b"\x00" * 3)
    with pytest.raises(InputError, match="offset 8"):
        ingest(p, tmp_path)


# -- attachments and metadata ------------------------------------------------------------------
def _library_extras(path: Path) -> tuple[list[Any], list[Any]]:
    with open(path, "rb") as f:
        r = make_reader(f)
        return list(r.iter_attachments()), list(r.iter_metadata())


def _records_of(data: bytes, op: int) -> list[tuple[int, int]]:
    """(offset, length) of the top-level records with opcode ``op`` in the data section."""
    out, pos = [], 8
    while pos < len(data) - 8:
        o, ln = data[pos], int.from_bytes(data[pos + 1 : pos + 9], "little")
        if o == 0x0F:  # data end: the summary follows
            break
        if o == op:
            out.append((pos, ln))
        pos += 9 + ln
    return out


def test_attachments_and_metadata_kept_as_the_library_reads_them(tmp_path):
    sys.path.insert(0, str(DATA))
    import gen_mcap

    path = DATA / "mcap_attachments.mcap"
    trial = ingest(path, tmp_path)
    atts, metas = _library_extras(path)
    assert len(atts) == len(gen_mcap.ATTACHMENTS) and len(metas) == len(gen_mcap.METADATA)
    mine = trial.attachments()
    assert len(mine) == len(atts)
    for m, a in zip(mine, atts, strict=True):
        assert (m["name"], m["media_type"], m["log_time"], m["create_time"]) == (
            a.name, a.media_type, a.log_time, a.create_time)
        assert Path(m["file"]).read_bytes() == a.data and m["bytes"] == len(a.data)
        assert m["crc"] == "ok" and m["source"] == "src"
        assert Path(m["file"]).parent == trial.path / "attachments" / "src"
    assert len({m["path"] for m in mine}) == len(mine)  # two of one name, both kept
    assert trial.attachment("photo.jpg") == atts[1].data
    assert trial.attachment("empty.bin") == b""
    with pytest.raises(InputError, match="2 attachments"):
        trial.attachment("notes.txt")
    with pytest.raises(InputError, match="no attachment"):
        trial.attachment("nope")
    assert [(r["source"], r["name"], r["metadata"]) for r in trial.metadata_records()] == [
        ("src", m.name, m.metadata) for m in metas]
    led = trial.manifest["ledger"]["src"]
    assert led["attachments"] == {"seen": 5, "kept": 5, "dropped": {}}
    assert led["metadata"] == {"seen": 3, "kept": 3, "dropped": {}}
    assert led["totals"] == {"seen": 20, "kept": 20, "dropped": {}}  # the messages, as before
    assert_matches_reference(path, tmp_path / "ref")  # and the messages as the library's


def test_attachment_crc_mismatch_kept_and_flagged(tmp_path):
    data = bytearray((DATA / "mcap_attachments.mcap").read_bytes())
    pos, ln = _records_of(bytes(data), 0x09)[1]  # photo.jpg
    data[pos + 9 + ln - 100] ^= 0xFF  # a byte of its content
    p = tmp_path / "crc.mcap"
    p.write_bytes(bytes(data))
    trial = ingest(p, tmp_path)
    a = next(e for e in trial.attachments() if e["name"] == "photo.jpg")
    assert a["crc"] == "mismatch" and a["bytes"] == 3000
    assert sum(e["crc"] == "ok" for e in trial.attachments()) == 4
    assert any("photo.jpg" in n and "CRC" in n for n in trial.sources[0]["notes"])
    assert trial.manifest["ledger"]["src"]["attachments"]["kept"] == 5


def test_file_cut_inside_an_attachment_counts_it(tmp_path):
    data = (DATA / "mcap_attachments.mcap").read_bytes()
    pos, ln = _records_of(data, 0x09)[-1]
    p = tmp_path / "cut.mcap"
    p.write_bytes(data[: pos + 9 + ln // 2])
    trial = ingest(p, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert led["attachments"] == {"seen": 5, "kept": 4, "dropped": {"truncated": 1}}
    assert led["bytes_skipped"]["truncated"] == 9 + ln // 2
    assert len(trial.attachments()) == 4


def test_summary_counts_attachments_the_data_section_lost(tmp_path):
    data = bytearray((DATA / "mcap_attachments.mcap").read_bytes())
    pos, ln = _records_of(bytes(data), 0x09)[0]
    data[pos : pos + 9 + ln] = b"\x00" * (9 + ln)  # wiped: garbage between records
    p = tmp_path / "lost.mcap"
    p.write_bytes(bytes(data))
    trial = ingest(p, tmp_path)
    led = trial.manifest["ledger"]["src"]
    assert led["attachments"] == {"seen": 5, "kept": 4, "dropped": {"missing": 1}}
    assert led["metadata"] == {"seen": 3, "kept": 3, "dropped": {}}
    assert trial.attachments()[0]["name"] == "photo.jpg"


def test_files_without_attachments_have_none(tmp_path):
    trial = ingest(DATA / "mcap_ros2.mcap", tmp_path)
    assert trial.attachments() == [] and trial.metadata_records() == []
    assert "attachments" not in trial.manifest and "metadata" not in trial.manifest
    assert "attachments" not in trial.manifest["ledger"]["src"]


@pytest.mark.parametrize("path", REAL, ids=lambda p: p.name)
def test_real_file_metadata_records_kept(path, tmp_path):
    trial = ingest(path, tmp_path)
    atts, metas = _library_extras(path)
    assert [(r["name"], r["metadata"]) for r in trial.metadata_records()] == [
        (m.name, m.metadata) for m in metas]
    assert len(trial.attachments()) == len(atts)
    led = trial.manifest["ledger"]["src"]
    assert led.get("metadata", {"seen": 0})["seen"] == len(metas)


def test_attachments_of_a_source_in_parts(tmp_path):
    """One source read from two files: each part's attachments and metadata kept, numbered on, the
    ledger summed."""
    import trialkit

    f = DATA / "mcap_attachments.mcap"
    g = tmp_path / "later.mcap"
    g.write_bytes(f.read_bytes())
    with pytest.warns(Warning):  # the copy repeats the times: its parts overlap
        trial = trialkit.ingest([f, g], tmp_path / "T", name="rig")
    atts = trial.attachments()
    assert [a["part"] for a in atts] == [1] * 5 + [2] * 5
    assert len({a["path"] for a in atts}) == 10
    assert [m["part"] for m in trial.metadata_records()] == [1] * 3 + [2] * 3
    led = trial.ledger["rig"]
    assert led["attachments"] == {"seen": 10, "kept": 10, "dropped": {}}
    assert led["metadata"] == {"seen": 6, "kept": 6, "dropped": {}}
