"""Shared test fixtures: where the real third-party data live, and temporary trials."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from hypothesis import settings

# `make test` (and CI) runs the property tests on a fixed, reproducible set of examples, so a run's
# verdict does not depend on the draw; `make fuzz` (HYPOTHESIS_PROFILE=explore) draws new ones.
settings.register_profile("ci", derandomize=True, print_blob=True)
settings.register_profile("explore", derandomize=False, print_blob=True)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

ROOT = Path(__file__).resolve().parents[1]
SHARED_DATA = Path(os.environ.get("TRIALKIT_SHARED_DATA", ROOT.parent / "shared" / "data"))


def shared_file(*parts: str) -> Path:
    """Path of a file under ../shared/data; the test is skipped when it is absent."""
    p = SHARED_DATA.joinpath(*parts)
    if not p.exists():
        pytest.skip(f"shared data not available: {p}")
    return p


@pytest.fixture
def shared() -> type:
    """Access to ../shared/data: ``shared.file("mavlink", "x.tlog")``; skips when absent."""

    class _S:
        root = SHARED_DATA
        file = staticmethod(shared_file)

    return _S
