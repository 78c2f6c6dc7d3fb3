"""Signs of life on one long file (issue #46): on a terminal, complete shows its stages (reading,
retargeting, TWTR's windows done of the total, writing); not when stderr is no terminal, nor with -q."""

import shutil
import subprocess
import sys

import pytest
from helpers import ASSETS

from tweenkit import stages
from tweenkit.core.keys import KeySpec
from tweenkit.options import CompletionOptions
from tweenkit.pipeline import complete

WALK = ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"


def test_a_completion_reports_its_stages_and_windows_done_of_the_total(tmp_path):
    seen = []
    with stages.shown(lambda stage, done, total: seen.append((stage, done, total))):
        complete(WALK, tmp_path / "w.bvh", CompletionOptions(KeySpec(every=10), "twtr"))
    names = [s for s, _, _ in seen]
    assert names.index("reading") < names.index("retargeting") < names.index("twtr windows") < names.index("writing")
    windows = [(d, t) for s, d, t in seen if s == "twtr windows"]
    assert windows[0][0] == 0 and windows[-1][0] == windows[-1][1] > 10  # from none to all of them
    assert all(d <= t for d, t in windows) and [d for d, _ in windows] == sorted(d for d, _ in windows)
    assert ("writing", 1, 1) in seen


def _run(*args: str, terminal: bool, quiet: bool = False) -> str:
    cmd = [sys.executable, "-m", "tweenkit.cli", *(["-q"] if quiet else []), "complete", str(WALK), *args]
    if not terminal:
        return subprocess.run(cmd, capture_output=True, text=True, check=True).stderr
    if shutil.which("script") is None:
        pytest.skip("util-linux script is not installed (it gives the command a terminal)")
    line = " ".join(f"'{a}'" for a in cmd)
    return subprocess.run(["script", "-qec", line, "/dev/null"], capture_output=True, text=True, check=True).stdout


def test_progress_shows_on_a_terminal_only(tmp_path):
    base = ("--every", "10", "--method", "twtr", "--force")
    assert "twtr windows" in _run(*base, "-o", str(tmp_path / "a.bvh"), terminal=True)
    assert "twtr windows" not in _run(*base, "-o", str(tmp_path / "b.bvh"), terminal=False)
    assert "twtr windows" not in _run(*base, "-o", str(tmp_path / "c.bvh"), terminal=True, quiet=True)
