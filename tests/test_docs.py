"""The documentation (issue #48): the README as a newcomer reads it, the docs site's strict build,
the CLI reference against the app, and the results page's plots against the benchmark JSON."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
TWEENKIT = Path(sys.executable).parent / "tweenkit"


def test_the_readme_opens_with_the_picture_then_install_and_quick_start():
    lines = README.splitlines()
    picture = next(i for i, ln in enumerate(lines) if ln.startswith("!["))
    assert picture < 5 and (ROOT / re.search(r"\]\(([^)]+)\)", lines[picture]).group(1)).is_file()
    head = "\n".join(lines[:60])
    assert "## Install" in head and "## Quick start" in head and "make demo" in head and "make test" in head
    for extra in ("[fbx]", "[train]", "[dask]", "[docs]"):
        assert f"'tweenkit{extra}'" in head
    assert len(lines) < 200


def _console_blocks(text: str) -> list[tuple[str, list[str]]]:
    """(command, printed lines) of every ``$ tweenkit ...`` line in the README's console blocks."""
    out = []
    for block in re.findall(r"```console\n(.*?)```", text, re.S):
        command, printed = None, []
        for line in block.splitlines():
            if line.startswith("$ "):
                if command:
                    out.append((command, printed))
                command, printed = line[2:], []
            else:
                printed.append(line)
        out.append((command, printed))
    return out


def _masked(lines) -> list[str]:
    """Lines with numbers and spacing masked (sizes, timings and figures vary), rules dropped."""
    kept = [re.sub(r"\s+", " ", re.sub(r"\d[\d.e+-]*", "#", ln)).strip() for ln in lines]
    return [ln for ln in kept if ln and not set(ln) <= set("┏┓┗┛━┳┻╇┡┩│┃┼─ ")]


def test_every_command_in_the_readme_runs_as_printed(tmp_path):
    (tmp_path / "examples").symlink_to(ROOT / "examples")
    env = {**os.environ, "NO_COLOR": "1", "COLUMNS": "100"}
    blocks = _console_blocks(README)
    assert len(blocks) >= 5
    for command, printed in blocks:
        args = command.split()
        assert args[0] == "tweenkit", command
        run = subprocess.run([TWEENKIT, *args[1:]], capture_output=True, text=True, cwd=tmp_path, env=env, timeout=300)
        assert run.returncode == 0, (command, run.stderr[-2000:])
        shown = [ln for ln in _masked(printed) if not ln.startswith(("┃", "│"))]
        said = [ln for ln in _masked((run.stdout + run.stderr).splitlines()) if not ln.startswith(("┃", "│"))]
        assert sorted(shown) == sorted(said), (command, shown, said)  # several files finish in any order
    python = re.search(r"```python\n(.*?)```", README, re.S).group(1)
    run = subprocess.run([sys.executable, "-c", python], capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert run.returncode == 0 and (tmp_path / "out" / "walk_cubic.bvh").is_file(), run.stderr[-2000:]


def _results(name: str) -> dict:
    return json.loads((ROOT / "docs" / "results" / f"{name}.json").read_text())


def test_the_readme_results_are_the_benchmark_figures():
    protocol = _results("lafan1_protocol")["results"]
    twtr = " / ".join(f"{protocol['twtr'][n]['l2p'] / protocol['slerp'][n]['l2p']:.2f}" for n in ("5", "15", "30", "45"))
    cubic = " / ".join(f"{protocol['cubic'][n]['l2p'] / protocol['slerp'][n]['l2p']:.2f}" for n in ("5", "15", "30", "45"))
    row = next(ln for ln in README.splitlines() if ln.startswith("| Bandai-Namco test split"))
    assert f"| {cubic} | {twtr} |" in row, (row, cubic, twtr)
    spacing = _results("shared_assets")["summary"]["geomean_by_spacing"]
    row = next(ln for ln in README.splitlines() if "shared characters" in ln)
    assert " / ".join(f"{spacing[e]:.2f}" for e in ("5", "10", "15", "30")) in row, (row, spacing)


pytest.importorskip("mkdocs")
pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    run = subprocess.run(
        [Path(sys.executable).parent / "mkdocs", "build", "--strict", "-d", out],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env=env,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]  # strict: a broken link, a missing page or any warning fails
    return out


def test_the_docs_site_builds_strict_with_every_page(site):
    for page in (
        "getting-started",
        "completing",
        "methods",
        "formats",
        "retargeting",
        "batch-ci",
        "viewer-server",
        "python-api",
        "cli",
        "model-card",
        "training",
        "benchmarks",
        "changelog",
    ):
        assert (site / page / "index.html").is_file(), page
    api = (site / "python-api" / "index.html").read_text()
    assert "complete_clip" in api and "CompletionOptions" in api  # from the docstrings


def test_the_cli_reference_lists_every_command_and_option_help_shows(site):
    from tweenkit.cli import click_command

    page = (site / "cli" / "index.html").read_text()
    seen = 0

    def walk(command, path: list[str]) -> None:
        nonlocal seen
        name = " ".join(path)
        assert f"<code>{name}</code>" in page or name in page, name
        for param in command.params:
            if getattr(param, "hidden", False) or param.param_type_name != "option":
                continue
            for opt in param.opts:
                assert opt in page, (name, opt)
                seen += 1
        for sub_name, sub in getattr(command, "commands", {}).items():
            walk(sub, [*path, sub_name])

    walk(click_command, ["tweenkit"])
    assert seen > 100


def test_the_plots_and_their_tables_come_from_the_benchmark_json(tmp_path):
    run = subprocess.run(
        [sys.executable, ROOT / "bench" / "plots.py", "--images", tmp_path, "--tables", tmp_path],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-2000:]
    page = (ROOT / "docs" / "benchmarks.md").read_text()
    for name in ("lafan1_protocol", "shared_assets", "speed_lengths"):
        assert (tmp_path / f"{name}.md").read_text() == (ROOT / "docs" / "results" / f"{name}.md").read_text(), name
        assert f'--8<-- "docs/results/{name}.md"' in page and f"images/plot_{name}.svg" in page
        assert (tmp_path / f"plot_{name}.svg").stat().st_size > 5000 and (ROOT / "docs" / "images" / f"plot_{name}.svg").is_file()
