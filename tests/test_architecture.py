"""The layers of the code (pyproject.toml's import-linter contract) hold, and the docs cited in
the code exist."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
# a repository path docs/... (not part of a URL such as https://lightning.ai/docs/...)
DOCS_PATH = re.compile(r"(?<![\w/.:-])docs/[\w./-]*[\w/]")


def test_import_layers_contract_is_kept():
    exe = shutil.which("lint-imports") or str(Path(sys.executable).parent / "lint-imports")
    res = subprocess.run([exe, "--no-cache"], cwd=ROOT, capture_output=True, text=True)
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-2000:]
    assert " 0 broken" in res.stdout


USER_PACKAGES = ("inference", "calibration", "data", "models", "geometry", "formats")


def test_studies_sit_above_every_package_a_user_imports():
    """The results writers (``src/studies/``) are research: the layer contract keeps them above
    the packages a user imports, so none of those can import a study (docs/architecture.md)."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["importlinter"]
    (layers,) = [c["layers"] for c in config["contracts"] if c["type"] == "layers"]

    def level(package: str) -> int:
        found = [i for i, layer in enumerate(layers) if re.search(rf"\bsrc\.{package}\b", layer)]
        assert len(found) == 1, f"src.{package} is in {len(found)} layers"
        return found[0]

    assert all(level("studies") < level(p) for p in USER_PACKAGES)
    assert level("studies") == level("benchmarks")  # siblings: neither imports the other
    assert (ROOT / "src" / "studies" / "__init__.py").is_file()


def cited_docs_paths() -> dict[str, list[str]]:
    """``docs/...`` path -> the files (and lines) citing it, in src/, tests/, conf/, README and
    the user guide (docs/guide/)."""
    files = [ROOT / "README.md", ROOT / "pyproject.toml", *sorted(ROOT.glob("docs/guide/*.md"))]
    for folder, pattern in (("src", "*.py"), ("tests", "*.py"), ("conf", "*.yaml")):
        files += sorted((ROOT / folder).rglob(pattern))
    cited: dict[str, list[str]] = {}
    for path in files:
        for i, line in enumerate(path.read_text().splitlines(), start=1):
            for m in DOCS_PATH.finditer(line):
                cited.setdefault(m.group(0).rstrip("/."), []).append(
                    f"{path.relative_to(ROOT)}:{i}"
                )
    return cited


def test_every_cited_docs_path_exists():
    cited = cited_docs_paths()
    assert {"docs/formats.md", "docs/conventions.md", "docs/paper.md"} <= set(cited)
    missing = {p: where for p, where in cited.items() if not (ROOT / p).exists()}
    assert missing == {}


def test_no_citation_of_specs_outside_the_repository():
    offenders = [
        f"{path.relative_to(ROOT)}:{i}"
        for folder in ("src", "tests", "conf")
        for path in sorted((ROOT / folder).rglob("*"))
        if path.suffix in (".py", ".yaml")
        for i, line in enumerate(path.read_text().splitlines(), start=1)
        if re.search(r"\bspecs/[\w-]+\.md", line) and "docs/" not in line
    ]
    assert offenders == []
