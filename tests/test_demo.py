"""`trialkit demo`: the whole pipeline on the bundled sample, as `make demo` runs it."""

from __future__ import annotations

import json
import math

from click.testing import CliRunner

from trialkit.cli import main


def test_demo_runs_end_to_end(tmp_path):
    r = CliRunner().invoke(main, ["demo", "--out", str(tmp_path / "d"), "--json"])
    assert r.exit_code == 0, r.output
    head = json.loads(r.stdout)
    assert (tmp_path / "d" / "report.html").stat().st_size > 10_000
    assert [s["name"] for s in head["segments"]] == ["I", "II", "III"]
    for s in head["segments"]:
        # the sample's towed body sits ~60 dB below the glider's motion, under its IMU noise: the
        # measured figure is a lower bound, and says so
        assert s["attenuation_is_lower_bound"] is True and 20 < s["attenuation_db"] < 80
        assert math.isfinite(s["variance"])
    assert head["ledger"]["glider"]["dropped"] == {"bad_crc": 6}
    assert 40 < head["sim"]["attenuation_db"] < 70
