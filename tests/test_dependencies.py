"""pyproject.toml's dependency floors are at least what the code uses."""

from __future__ import annotations

import re
from pathlib import Path

import pytest
from packaging.requirements import Requirement
from packaging.version import Version

ROOT = Path(__file__).resolve().parents[1]

# an API the code uses (a string found in src/) -> the first release of the package that has it
NEEDS = [
    ("scipy", "1.14", "scalar_first"),  # Rotation.from_quat / as_quat(scalar_first=...)
    ("scipy", "1.10", "make_smoothing_spline"),
    ("torch", "2.5", "torch.serialization.safe_globals"),  # the context manager
    ("torchvision", "0.20", "torch.serialization.safe_globals"),  # the torch 2.5 release
    ("lightning", "2.2", "_hydra_subprocess_cmd"),
]


def _floors() -> dict[str, Version]:
    tomllib = pytest.importorskip("tomllib")
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    out = {}
    for dep in deps:
        req = Requirement(dep)
        lows = [Version(s.version) for s in req.specifier if s.operator in (">=", "==", "~=")]
        if lows:
            out[req.name] = max(lows)
    return out


def test_floors_cover_the_apis_in_use():
    source = "\n".join(p.read_text() for p in (ROOT / "src").rglob("*.py"))
    floors = _floors()
    for package, version, api in NEEDS:
        if re.search(re.escape(api), source):
            assert floors[package] >= Version(version), (package, str(floors[package]), api)
