"""Bad options and outputs that cannot be written: a clean one-line error, the documented exit code and no file left."""

import os
import subprocess
import sys
from pathlib import Path

import pytest
from helpers import one_error_line


@pytest.mark.parametrize(
    "args, words", [(["--fps", "inf"], ("--fps",)), (["--keys", "0,1e26"], ("--keys",)), (["--fps", "nan"], ("--fps",))]
)
def test_bad_numbers_are_usage_errors(args, words, cli, bandai_clips, tmp_path):
    one_error_line(cli("complete", bandai_clips[0], "-o", tmp_path / "o.bvh", "--method", "slerp", *args), 2, *words)


def test_outputs_that_cannot_be_written(cli, bandai_clips, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    one_error_line(
        cli("complete", bandai_clips[0], "-o", blocker / "o.bvh", "--every", "5", "--method", "slerp"), 2, "cannot write"
    )
    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):
            pytest.skip("running as a user who may write anywhere")
        one_error_line(
            cli("complete", bandai_clips[0], "-o", locked / "o.bvh", "--every", "5", "--method", "slerp"), 2, "cannot write"
        )
    finally:
        os.chmod(locked, 0o700)


def test_a_report_that_cannot_be_written_stops_the_run_before_the_output(cli, bandai_clips, tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    out = tmp_path / "o.bvh"
    one_error_line(
        cli("complete", bandai_clips[0], "-o", out, "--every", "5", "--method", "slerp", "--report", blocker / "r.json"),
        2,
        "cannot write",
    )
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == ["a_file"]


def test_the_console_scripts_usage_errors_are_one_line(tmp_path):
    exe = Path(sys.executable).with_name("tweenkit")
    for args in (["complete", "x.bvh", "--no-such-option"], ["complete"], ["no-such-command"]):
        run = subprocess.run([exe, *args], capture_output=True, text=True)
        assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1 and run.stderr.startswith("error: "), run.stderr
