"""README.md and the user guide (docs/guide/*.md) are a contract: the walk-through runs
verbatim, every other command composes, every link and path resolves.

- ``test_walkthrough_runs_verbatim`` (slow; CI runs it): the bash block after
  ``<!-- walkthrough -->`` (in docs/guide/walkthrough.md) runs as written, in a fresh copy of the
  repository, and leaves what the guide says it leaves.
- ``test_readme_command_composes``: every other ``python -m src.<app> ...`` command of the README
  and of the guide (code blocks and inline code) goes through the app's own command line with
  ``--cfg job`` (placeholders such as ``<ckpt>`` or ``...`` filled with test paths; a
  ``--multirun`` sweep is composed once per swept value), so a command that stops composing fails
  the suite. ``src.report`` (no Hydra) runs for real on a small fake multirun folder.
- ``test_links_and_paths_resolve``: every relative link (with its ``#anchor``) and every
  repository path (``src/...``, ``conf/...``, ``samples/...``, ...) they mention exists.
- the results numbers of the README's table and of docs/guide/results.md are the results files'.
"""

from __future__ import annotations

import itertools
import json
import os
import re
import shlex
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from src.utils.app_help import defaults_groups
from tests.conftest import ROOT, compose_config, run_app

README = ROOT / "README.md"
GUIDE = ROOT / "docs" / "guide"
# the pages whose commands compose and whose links resolve: the README and the user guide
DOCS = [README, *sorted(GUIDE.glob("*.md"))]
WALKTHROUGH = GUIDE / "walkthrough.md"
RESULTS_PAGE = GUIDE / "results.md"
MARK = "<!-- walkthrough -->"
HYDRA_APPS = ("train", "eval", "simulate", "prepare", "bench", "correct", "export", "calibrate")
README_MAX_LINES = 200
# the walk-through's time budget on a 2-core machine (docs/guide/walkthrough.md: "a few minutes")
WALKTHROUGH_BUDGET_S = 300


def walkthrough_lines(text: str) -> list[str]:
    """The lines between the walk-through marker and the next heading (or the end)."""
    lines = text[text.index(MARK) + len(MARK) :].splitlines()
    fenced = False
    for n, line in enumerate(lines):
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and line.startswith("#"):
            return lines[:n]
    return lines


def walkthrough_block(text: str) -> str:
    """The bash code blocks between the walk-through marker and the next heading."""
    lines = text[text.index(MARK) + len(MARK) :].splitlines()
    blocks, current, fenced = [], None, False
    for line in lines:
        if line.startswith("```"):
            fenced = not fenced
            if fenced and line.strip() == "```bash":
                current = []
            elif not fenced and current is not None:
                blocks.append("\n".join(current))
                current = None
            continue
        if not fenced and line.startswith("#"):
            break
        if fenced and current is not None:
            current.append(line)
    if not blocks:
        raise AssertionError(f"no bash block after {MARK}")
    return "\n".join(blocks) + "\n"


def readme_commands(text: str) -> list[str]:
    """Every ``python -m src.<app> ...`` command of a page outside the walk-through, one line
    each (``python -m src.<app>`` written as a pattern is no command)."""
    if MARK in text:
        start = text.index(MARK)
        after = text[start + len(MARK) :]
        skipped = "\n".join(walkthrough_lines(text))
        text = text[:start] + after[after.index(skipped) + len(skipped) :]
    commands = []
    # code blocks: one command per line (after `&&`), comments dropped by shlex later
    for block in re.findall(r"```bash\n(.*?)```", text, re.S):
        for line in block.splitlines():
            if "python -m src." in line:
                commands.append(line[line.index("python -m src.") :])
    # inline code, possibly wrapped over two lines; `\|` is a table's escaped `|`
    for code in re.findall(r"`(python -m src\.[^`]+)`", re.sub(r"```.*?```", "", text, flags=re.S)):
        code = " ".join(code.replace("\\|", "|").split())
        # `target=a|b|c`: one command per alternative
        alt = re.search(r"(\S+=)(\w+(?:\|\w+)+)", code)
        if alt:
            commands += [
                code.replace(alt.group(0), alt.group(1) + v) for v in alt.group(2).split("|")
            ]
        else:
            commands.append(code)
    commands = [c for c in commands if re.match(r"python -m src\.\w+(\s|$)", c)]
    return list(dict.fromkeys(commands))  # each once, in order


@pytest.fixture(scope="module")
def test_paths(tmp_path_factory) -> dict[str, str]:
    """Files the placeholders point at: a checkpoint path, a processed folder with a verify
    report, a finished fake multirun and an eval run folder (for src.report)."""
    root = tmp_path_factory.mktemp("readme")
    processed = root / "processed"
    processed.mkdir()
    (processed / "verify_report.json").write_text(
        json.dumps({f"seq{n:02d}": {"table1_input_epe_px": 5.0, "table1_cv_epe_px": 0.2}
                    for n in (1, 2)})
    )  # fmt: skip
    multirun = root / "multiruns" / "2026-01-01_00-00-00"
    for num, sensors in enumerate(("none", "full")):
        job = multirun / str(num)
        (job / ".hydra").mkdir(parents=True)
        net = {"_target_": "src.models.components.rsposenet.RsPoseNet"}
        model = {"_target_": "src.models.pose_module.RsPoseLitModule", "sensors": sensors}
        (job / ".hydra" / "config.yaml").write_text(
            yaml.safe_dump({"model": {**model, "net": net}})
        )
        (job / "metrics.json").write_text(
            json.dumps({"test/seq02/epe": 1.0 + num, "test/seq02/ratio": 0.9,
                        "test/seq02/epe_input": 5.0})
        )  # fmt: skip
    eval_run = root / "eval"
    eval_run.mkdir()
    (eval_run / "metrics.json").write_text(json.dumps({"test/seq02/epe": 0.5}))
    (eval_run / "odometry.json").write_text(json.dumps({"rs": {"ate_rmse": 0.1}}))
    return {
        "ckpt": str(root / "run" / "checkpoints" / "best.ckpt"),
        "processed": str(processed),
        "multirun": str(multirun),
        "eval": str(eval_run),
        "file": str(root / "weights.pth"),
        "dir": str(root / "folder"),
    }


def fill(token: str, paths: dict[str, str]) -> str:
    """A command-line token with its placeholder (``<...>``, or ``...`` as a value) filled."""
    key, eq, value = token.partition("=")
    if not eq:
        key, value = "", token
    if value.endswith("verify_report.json"):  # a report to read: the test's
        new = str(Path(paths["processed"]) / "verify_report.json")
        return f"{key}={new}" if eq else new
    if "<" not in value and value != "...":
        return token
    name = re.search(r"<([^>]*)>", value).group(1) if "<" in value else ""
    if "ckpt" in key or "ckpt" in name:
        new = paths["ckpt"]
    elif name == "time":
        new = paths["multirun"]
    elif name == "eval_run_folder":
        new = paths["eval"]
    elif name == "its_odometry.json":
        new = str(Path(paths["eval"]) / "odometry.json")
    elif key == "input" and name in ("recording", "seq"):  # a recording to correct
        new = paths["dir"]
    elif key.endswith(("root", "raw_dir", "out_dir")) or "folder" in name or name in ("out", "dir"):
        new = paths["processed"] if key.endswith("root") else paths["dir"]
    elif name in ("file", "yaml") or name.endswith("_file"):
        new = paths["file"]
    elif name == "p":
        new = "gpu"
    elif name in ("id", "run_id"):
        new = "run0id"
    elif name == "run":  # a training run folder, alone or in a list
        new = value.replace("<run>", paths["dir"])
    else:
        raise AssertionError(f"placeholder {token!r}: no test value for it (add one)")
    return f"{key}={new}" if eq else new


def split_command(command: str, paths: dict[str, str]) -> tuple[str, list[list[str]]]:
    """``(app, [args of each job])``: placeholders filled, ``--multirun`` sweeps expanded."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    # a placeholder is one word: `<processed folder>` -> `<processed_folder>`
    command = re.sub(r"<[^>]*>", lambda m: m.group(0).replace(" ", "_"), command)
    words = shlex.split(command, comments=True)
    assert words[:2] == ["python", "-m"] and words[2].startswith("src."), command
    app, args = words[2][len("src.") :], [fill(w, paths) for w in words[3:]]
    if app not in HYDRA_APPS or "--multirun" not in args:
        return app, [args]
    args = [a for a in args if a != "--multirun"]
    choices = []
    for arg, parsed in zip(args, OverridesParser.create().parse_overrides(args), strict=True):
        if parsed.is_sweep_override():
            choices.append(
                [f"{parsed.get_key_element()}={v}" for v in parsed.sweep_string_iterator()]
            )
        else:
            choices.append([arg])
    return app, [list(job) for job in itertools.product(*choices)]


PAGE_COMMANDS = {page: readme_commands(page.read_text()) for page in DOCS}
COMMANDS = list(dict.fromkeys(c for commands in PAGE_COMMANDS.values() for c in commands))


def test_readme_commands_found():
    """The extraction sees the README's and the guide's commands (a broken regex must not pass
    vacuously)."""
    apps = {c.split()[2] for c in COMMANDS}
    assert {
        "src.train",
        "src.eval",
        "src.simulate",
        "src.prepare",
        "src.bench",
        "src.report",
        "src.correct",
        "src.export",
        "src.calibrate",
    } <= apps
    assert len(COMMANDS) >= 40
    assert len(PAGE_COMMANDS[README]) >= 8  # one per kind of recording, calibrate
    pages = ("correct", "camera-files", "calibrate", "exports", "experiments", "sweeps")
    assert all(PAGE_COMMANDS[GUIDE / f"{p}.md"] for p in pages)
    assert any("hydra/launcher=slurm" in c for c in COMMANDS)
    assert not any("logs/walkthrough" in c for c in COMMANDS)  # the walk-through runs instead
    # the commands a user copies read the shipped samples, never the project's ../shared data
    assert any("input=samples/karma.mp4" in c for c in PAGE_COMMANDS[README])
    assert any("input=samples/phone-cc9pro-car" in c for c in PAGE_COMMANDS[README])
    assert [p.name for p in DOCS if "../shared" in p.read_text()] == []


@pytest.mark.parametrize("command", COMMANDS, ids=range(len(COMMANDS)))
def test_readme_command_composes(command, test_paths, monkeypatch, capsys, tmp_path):
    app, jobs = split_command(command, test_paths)
    if app == "report":
        from src.report import main

        (args,) = jobs
        if not any(a == "--out" for a in args):
            args += ["--out", str(tmp_path / "report")]
        written = main(args)
        assert written and all(Path(p).is_file() for p in written.values())
        return
    groups = set(defaults_groups(app))  # `group=option` picks a file: not a config value
    for args in jobs:
        shown = ["--help"] if "--help" in args else ["--cfg", "job"]
        args = [a for a in args if a != "--help"]
        code = run_app(app, [*args, *shown], monkeypatch)
        out = capsys.readouterr()
        assert code == 0, f"{command}\n  -> {' '.join(args)}\n{out.out[-2000:]}{out.err[-2000:]}"
        if shown == ["--cfg", "job"]:
            cfg = yaml.safe_load(out.out)
            for arg in args:  # every plain override reached the config
                key, eq, value = arg.partition("=")
                if eq and key not in groups and not key.startswith(("hydra", "+", "~")):
                    node = cfg
                    for part in key.split("."):
                        node = node[part]
                    if not isinstance(node, dict | list) and "," not in value:
                        assert str(node) == value or yaml.safe_load(value) == node, (arg, node)
        else:
            assert "== Configuration groups ==" in out.out


def test_the_slurm_line_asks_for_one_task_per_device(test_paths, monkeypatch):
    """The README's SLURM line: SLURM's tasks per node and nodes match Lightning's devices and
    nodes (Lightning checks them with the variables SLURM sets from the submission)."""
    from lightning.fabric.plugins.environments import SLURMEnvironment
    from omegaconf import OmegaConf

    (line,) = [c for c in COMMANDS if "hydra/launcher=slurm" in c]
    _, jobs = split_command(line, test_paths)
    for args in jobs:
        cfg = compose_config("train", args)
        launcher = OmegaConf.to_container(cfg.hydra.launcher, resolve=True)
        assert launcher["_target_"].endswith("SlurmLauncher")
        devices, nodes = int(cfg.trainer.devices), int(cfg.trainer.get("num_nodes", 1))
        assert devices == 4 and launcher["tasks_per_node"] == devices
        assert launcher["gpus_per_node"] == devices and launcher["nodes"] == nodes
        monkeypatch.setenv("SLURM_NTASKS_PER_NODE", str(launcher["tasks_per_node"]))
        monkeypatch.setenv("SLURM_NNODES", str(launcher["nodes"]))
        monkeypatch.setenv("SLURM_JOB_NAME", "imu_ablation")  # not an interactive session
        SLURMEnvironment().validate_settings(num_devices=devices, num_nodes=nodes)
        # what the README's line lacked before: submitit's default of one task per node
        monkeypatch.setenv("SLURM_NTASKS_PER_NODE", "1")
        with pytest.raises(ValueError, match="does not match"):
            SLURMEnvironment().validate_settings(num_devices=devices, num_nodes=nodes)


def test_debug_presets_do_what_the_guide_says():
    text = (GUIDE / "configs.md").read_text()
    assert "`logs/debug/runs/<time>/`" in text and "no logger and no callbacks" in text
    for preset in ("fdr", "limit", "overfit"):
        cfg = compose_config("train", [f"debug={preset}"])
        assert cfg.task_name == "debug" and cfg.logger is None and cfg.callbacks is None
        assert cfg.trainer.accelerator == "cpu" and cfg.trainer.devices == 1
        assert cfg.data.num_workers == 0 and cfg.trainer.detect_anomaly is True
        assert "/debug/runs/" in cfg.hydra.run.dir


def test_help_lists_the_apps_own_groups(monkeypatch, capsys):
    """--help of train lists sweep and hydra/launcher and no evaluation experiment; simulate and
    prepare list no training groups; eval lists the evaluation experiments."""

    def groups(app: str) -> dict[str, list[str]]:
        assert run_app(app, ["--help"], monkeypatch) == 0
        text = capsys.readouterr().out
        body = text.split("== Configuration groups ==")[1].split("== Config ==")[0]
        return {
            k.strip(): [o.strip() for o in v.split(",")]
            for k, _, v in (line.partition(":") for line in body.splitlines()[2:] if ":" in line)
        }

    train = groups("train")
    assert {"trainer", "logger", "callbacks", "debug", "data", "model"} <= set(train)
    assert "ddp_sim" in train["trainer"]
    assert "imu_ablation" in train["sweep"] and "seed_study" in train["sweep"]
    assert {"slurm", "submitit_slurm", "basic"} <= set(train["hydra/launcher"])
    assert "paper_rsposenet" in train["experiment"]
    assert "generalization_whu" not in train["experiment"]
    listed = {app: groups(app) for app in ("simulate", "prepare")}
    for app in ("simulate", "prepare"):
        no_training = {"model", "trainer", "callbacks", "logger", "experiment", "data"}
        assert not no_training & set(listed[app])
        assert "paths" in listed[app] and "hydra/launcher" in listed[app]
    assert listed["prepare"]["flow"] == ["dis", "raft"]
    assert groups("eval")["experiment"] == ["generalization_whu"]
    # src.bench needs no target for its help; a run without one asks for it by name
    targets = sorted(p.stem for p in (ROOT / "conf" / "target").glob("*.yaml"))
    assert {"correct", "prepare", "rectify", "sim", "train"} <= set(targets)
    assert groups("bench")["target"] == targets
    assert run_app("bench", [], monkeypatch) == 2
    assert f"error: give target=<name>, one of {targets}" in capsys.readouterr().err


@pytest.mark.parametrize("app", ["train", "eval", "prepare", "simulate", "correct", "export"])
def test_cfg_job_resolve_prints_the_resolved_config(app, monkeypatch, capsys):
    """``--cfg job --resolve`` works for every app (a resolver's list, e.g. the W&B tags, can be
    stored back into the config)."""
    assert run_app(app, ["--cfg", "job", "--resolve"], monkeypatch) == 0
    out = capsys.readouterr().out
    assert "${" not in out and "task_name:" in out
    if app == "train":
        assert "- sensors=full" in out  # ${concat:${tags},[...]} resolved


def test_no_double_slash_in_paths():
    """paths.data_dir / log_dir join without `//` (it showed in results.md headers)."""
    cfg = compose_config("train", [])
    from omegaconf import OmegaConf

    for key in ("data_dir", "log_dir"):
        assert "//" not in OmegaConf.select(cfg, f"paths.{key}")
    assert "//" not in str(cfg.data.root) and "//" not in str(cfg.data.raw_dir)


def _copy_repo(dest: Path) -> None:
    """The repository's files (tracked, and new ones not ignored): what a fresh clone holds."""
    listed = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=ROOT, capture_output=True, check=True,
    ).stdout.decode().split("\0")  # fmt: skip
    for rel in filter(None, listed):
        src = ROOT / rel
        if src.is_file():
            (dest / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / rel)


@pytest.mark.slow
def test_walkthrough_runs_verbatim(tmp_path):
    """The guide's walk-through, pasted into bash in a fresh copy of the repository."""
    block = walkthrough_block(WALKTHROUGH.read_text())
    lines = [line for line in block.splitlines() if line.strip()]
    assert all(line.startswith(("python -m src.", "rm -rf logs/walkthrough")) for line in lines)
    repo = tmp_path / "repo"
    _copy_repo(repo)
    env = {k: v for k, v in os.environ.items() if k != "PROJECT_ROOT"}  # the copy's own root
    env.update(
        PATH=f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '')}",
        WANDB_MODE="offline",
        PYTHONUNBUFFERED="1",
    )
    start = time.perf_counter()
    out = subprocess.run(
        ["bash", "-euo", "pipefail", "-c", block],
        cwd=repo, env=env, capture_output=True, text=True, timeout=1800,
    )  # fmt: skip
    elapsed = time.perf_counter() - start
    assert out.returncode == 0, out.stdout[-4000:] + out.stderr[-4000:]
    print(f"walk-through: {elapsed:.0f} s wall, load average {os.getloadavg()}")
    w = repo / "logs" / "walkthrough"
    for name in ("raw/dataset-seq2/dso/cam1/images", "processed/seq02/cam1/images"):
        assert any((w / name).iterdir()), name
    assert (w / "processed" / "verify_report.md").is_file()
    for run in ("pose", "depth"):
        assert (w / run / "checkpoints" / "best.ckpt").is_file()
        # callbacks.last_checkpoint=null: no resumable checkpoint
        assert not (w / run / "checkpoints" / "last.ckpt").exists()
    pose = json.loads((w / "pose" / "metrics.json").read_text())
    assert pose["test/seq02/epe"] < pose["test/seq02/epe_input"], pose  # it learned something
    evaluation = json.loads((w / "eval" / "metrics.json").read_text())
    assert evaluation["test/seq02/epe_input"] > 0
    corrected = {p.name for p in (w / "eval" / "corrected" / "seq02").glob("*/*.png")}
    assert corrected and corrected <= {
        p.name for p in (w / "processed/seq02/cam1/images").iterdir()
    }
    for name in ("ablation.md", "ablation.png", "verification.md"):
        assert (w / "report" / name).is_file(), name
    assert "GS1 pred" in (w / "report" / "verification.md").read_text()
    # src.correct on the raw recording: every frame written (or skipped with a reason), scored
    summary = json.loads((w / "corrected" / "summary.json").read_text())
    raw_frames = len(list((w / "raw/dataset-seq2/dso/cam1/images").iterdir()))
    assert summary["frames_written"] + len(summary["frames_skipped"]) == raw_frames, summary
    assert len(list((w / "corrected" / "frames").glob("*.png"))) == summary["frames_written"] > 0
    score = summary["score"]
    assert score["epe_corrected"] < score["epe_input"], score  # the trained networks help
    if os.getloadavg()[0] < 1.5:  # an idle machine: the guide's "few minutes" must hold
        assert elapsed <= WALKTHROUGH_BUDGET_S, f"{elapsed:.0f} s"


def _results_parts() -> list[tuple[str, str]]:
    """docs/guide/results.md cut at its ``##`` headings (its preamble left out): ``(text,
    results files' text)`` per part, the results files being the ``docs/results/*.md`` the part
    links to."""
    text = RESULTS_PAGE.read_text()
    parts = re.split(r"\n(?=## )", text)[1:]
    out = []
    for part in parts:
        files = sorted(set(re.findall(r"docs/results/[\w.]+\.md", part)))
        assert files, f"a results part links no results file: {part[:80]!r}"
        out.append((part, "\n".join((ROOT / f).read_text() for f in files)))
    return out


def test_results_numbers_come_from_the_results_files():
    """Every headline number of docs/guide/results.md is one the report wrote, in a results file
    that part of the page links to."""
    parts = _results_parts()
    table2, results = parts[0]
    numbers = re.findall(r"\d+\.\d{3}", table2)
    assert len(numbers) >= 16, numbers  # the table's 16 values, at least
    assert [n for n in numbers if n not in results] == []
    minutes = re.search(r"\((\d+\.\d) min on", table2).group(1)
    assert f"{minutes} min of wall-clock time" in results
    for part, results in parts[1:]:
        numbers = re.findall(r"\d+\.\d+x?|\d+(?:\.\d)?%", part)
        assert numbers, part[:80]
        assert [n for n in numbers if n not in results] == [], part[:80]


def _section(text: str, heading: str) -> str:
    start = text.index(f"\n## {heading}\n")
    end = text.find("\n## ", start + 1)
    return text[start : end if end > 0 else len(text)]


def test_readme_results_table_numbers_are_the_results_files():
    """Each row of the README's results table links its results files, and every number in the
    row is in one of them; every results file is linked."""
    rows = [r for r in _section(README.read_text(), "Results").splitlines() if r.startswith("| ")]
    rows = rows[1:]  # the header
    assert len(rows) >= 8
    linked = set()
    for row in rows:
        files = re.findall(r"\]\((docs/results/[\w.]+\.md)\)", row)
        assert files, row
        linked |= set(files)
        results = "\n".join((ROOT / f).read_text() for f in files)
        headline = row.split("|")[2]
        numbers = re.findall(r"\d+\.\d+%?|\d+%", headline)
        assert [n for n in numbers if n not in results] == [], row
    every = {f"docs/results/{p.name}" for p in (ROOT / "docs" / "results").glob("*.md")}
    assert every - linked == set()


def test_readme_image_only_paragraph_is_the_results_files_conclusion():
    """Under the results table, the README says why image-only learns nothing here in the words
    (and numbers) that docs/results/image_only.md's conclusion was written with."""
    results = (ROOT / "docs" / "results" / "image_only.md").read_text()
    conclusion = _section(results, "Conclusion").split("\n\n")[1]
    assert " ".join(conclusion.split()) in " ".join(_section(README.read_text(), "Results").split())


def test_readme_is_short():
    """The front door: at most README_MAX_LINES lines; the rest lives in docs/guide/."""
    lines = README.read_text().splitlines()
    assert len(lines) <= README_MAX_LINES, len(lines)


# a repository path as the pages write it (not part of a URL, a `../` link or another path)
REPO_PATH = re.compile(
    r"(?<![\w/.:~-])(?:src|conf|docs|tests|samples|notebooks|sweeps|\.ci)/[\w./<>*-]*"
)
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)\)")


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to dashes."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    return re.sub(r"[^\w\- ]", "", text).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    text = re.sub(r"```.*?```", "", page.read_text(), flags=re.S)
    return {_slug(m) for m in re.findall(r"^#+ (.+)$", text, re.M)}


def _ignored(rel: str) -> bool:
    """A path git ignores (made by a run, or a local file such as conf/local/default.yaml)."""
    out = subprocess.run(["git", "check-ignore", "-q", rel], cwd=ROOT, capture_output=True)
    return out.returncode == 0


@pytest.mark.parametrize("page", DOCS, ids=[str(p.relative_to(ROOT)) for p in DOCS])
def test_links_and_paths_resolve(page):
    """Every relative link of the page (with its anchor) and every repository path it mentions
    (``<placeholder>`` and ``*`` as wildcards) exists."""
    text = page.read_text()
    broken = []
    links = LINK.findall(text)
    for target in links:
        if re.match(r"[a-z]+:", target):  # https:, mailto:
            continue
        path, _, anchor = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(target)
        elif anchor and dest.suffix == ".md" and anchor not in _anchors(dest):
            broken.append(f"{target} (no such heading)")
    paths = {m.group(0).rstrip(".") for m in REPO_PATH.finditer(text)} - {"samples/s"}  # a unit
    for rel in sorted(paths):
        pattern = re.sub(r"<[^>]*>", "*", rel).rstrip("/")
        if "*" in pattern:
            found = any(ROOT.glob(pattern))
        else:
            found = (ROOT / pattern).exists() or _ignored(pattern)
        if not found:
            broken.append(rel)
    assert broken == [], f"{page.relative_to(ROOT)}: {broken}"
    if page == README:
        assert len(links) >= 20 and len(paths) >= 10  # the patterns see the page
