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


def _top_level_imports() -> dict[str, str]:
    """Third-party top-level module -> a ``file:line`` of src/ importing it."""
    import ast
    import sys

    found: dict[str, str] = {}
    for path in sorted((ROOT / "src").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names = [node.module]
            else:
                continue
            for name in names:
                top = name.split(".")[0]
                own = ("src", "__future__", "__main__")
                if top not in own and top not in sys.stdlib_module_names:
                    found.setdefault(top, f"{path.relative_to(ROOT)}:{node.lineno}")
    return found


def test_every_imported_package_is_a_declared_dependency():
    """A package src/ imports is in pyproject.toml's dependencies (a fresh venv installs only
    those), not only present by hand or through another package."""
    from importlib.metadata import packages_distributions

    from packaging.utils import canonicalize_name

    tomllib = pytest.importorskip("tomllib")
    deps = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["dependencies"]
    declared = {canonicalize_name(Requirement(d).name) for d in deps}
    dists = packages_distributions()
    missing = {
        module: where
        for module, where in _top_level_imports().items()
        if not {canonicalize_name(d) for d in dists.get(module, [module])} & declared
    }
    assert missing == {}
