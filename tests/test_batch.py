"""Batch and CI mode: folders of real files with broken ones among them, shards, re-runs, gates, Ctrl-C."""

import json
import shutil
import subprocess
import sys
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pytest
from helpers import interrupt_a_batch, raw_block

from tweenkit import batch
from tweenkit.core.keys import KeySpec
from tweenkit.options import CompletionOptions


def test_folder_with_broken_files(cli, library, tmp_path):
    out, summary, junit = tmp_path / "out", tmp_path / "s.json", tmp_path / "j.xml"
    res = cli(
        "complete",
        library,
        "-o",
        out,
        "--every",
        "10",
        "--method",
        "slerp",
        "--jobs",
        "2",
        "--summary",
        summary,
        "--junit",
        junit,
    )
    assert res.exit_code == 1
    assert "5 completed, 3 failed, 0 skipped" in res.output
    records = {Path(r["input"]).name: r for r in json.loads(summary.read_text())["files"]}
    assert {n for n, r in records.items() if r["status"] == "failed"} == {"truncated.bvh", "not_a_glb.glb", "infinite.bvh"}
    assert all(r["error"] and Path(r["input"]).name in r["error"] for r in records.values() if r["status"] == "failed")
    # Outputs mirror the input tree; the broken files leave nothing behind.
    written = sorted(str(p.relative_to(out)) for p in out.rglob("*") if p.is_file() and not p.name.startswith("."))
    expected = sorted(str(p.relative_to(library)) for p in library.rglob("*") if p.is_file() and "broken" not in p.parts)
    assert written == expected
    for rel in expected:
        if rel.endswith(".bvh"):
            a, b = raw_block((library / rel).read_text()), raw_block((out / rel).read_text())
            keys = sorted(set(range(0, len(a), 10)) | {len(a) - 1})
            assert (
                np.abs(a[keys] - b[keys]).max() < 1e-4 and records[Path(rel).name]["report"]["clips"][0]["frames_generated"] > 0
            )
    suite = ElementTree.parse(junit).getroot()
    assert suite.get("tests") == "8" and suite.get("failures") == "3"
    failures = [c for c in suite.iter("testcase") if c.find("failure") is not None]
    assert {Path(c.get("name")).name for c in failures} == {"truncated.bvh", "not_a_glb.glb", "infinite.bvh"}


def test_shards_cover_every_input_once(library):
    found = batch.find_inputs([library])
    shards = [batch.shard(found, f"{i}/3") for i in (1, 2, 3)]
    names = [str(rel) for s in shards for _, rel in s]
    assert sorted(names) == sorted(str(rel) for _, rel in found) and len(names) == len(set(names)) == 8
    assert batch.shard(found, "2/3") == shards[1]  # the same on every call (and machine: a hash of the path)


def test_skip_existing_redoes_only_failed_and_changed_files(library, tmp_path):
    out = tmp_path / "out"
    options = {"options": CompletionOptions(KeySpec(every=10), "slerp")}

    def once():
        jobs = batch.plan("complete", batch.find_inputs([library]), out)
        return {
            Path(r.input).name: r.status
            for r in batch.run("complete", jobs, options=options, workers=2, skip_existing=True, out_dir=out).records
        }

    first = once()
    assert sorted(first.values()).count("completed") == 5
    changed = next((library / "walks").glob("*.bvh"))
    changed.write_text(changed.read_text() + "\n")  # the same clip, a new file
    second = once()
    assert second[changed.name] == "completed"
    assert {n for n, s in second.items() if s == "skipped"} == {n for n, s in first.items() if s == "completed"} - {changed.name}
    assert {n for n, s in second.items() if s == "failed"} == {"truncated.bvh", "not_a_glb.glb", "infinite.bvh"}


def test_quality_gate_fails_a_file_and_shows_in_the_summary(cli, bandai_clips, tmp_path):
    src = tmp_path / "in"
    src.mkdir()
    for c in bandai_clips[:2]:
        shutil.copy(c, src / c.name)
    summary = tmp_path / "s.json"
    res = cli(
        "complete",
        src,
        "-o",
        tmp_path / "out",
        "--every",
        "10",
        "--method",
        "slerp",
        "--fail-on",
        "frames_generated>0",
        "--summary",
        summary,
    )
    assert res.exit_code == 1 and "quality gate frames_generated>0 broken" in res.output
    records = json.loads(summary.read_text())["files"]
    assert all(r["status"] == "failed" and "frames_generated = " in r["error"] for r in records)
    ok = cli("complete", src, "-o", tmp_path / "out2", "--every", "10", "--method", "slerp", "--fail-on", "keyframe_error_deg>0")
    assert ok.exit_code == 0, ok.output
    assert cli("complete", src, "-o", tmp_path / "out3", "--fail-on", "foot_sliding~2").exit_code == 2


CRASH = """
import json, os, sys
from pathlib import Path
from tweenkit import batch
real = batch._process
def crashing(task, job, options, gates):
    if job.input.name == "figure.usdz":
        os._exit(11)  # as a segfault in a native library would end the process
    return real(task, job, options, gates)
batch._process = crashing
library, out = Path(sys.argv[1]), Path(sys.argv[2])
result = batch.run("convert", batch.plan("convert", batch.find_inputs([library]), out, to="bvh"), workers=2, out_dir=out)
print(json.dumps({Path(r.input).name: [r.status, r.error] for r in result.records}))
"""


def test_a_worker_that_dies_fails_only_its_file(library, tmp_path):
    # In a fresh interpreter (forked workers inherit the patched function; this one has torch loaded).
    run = subprocess.run([sys.executable, "-c", CRASH, library, tmp_path / "out"], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    status = json.loads(run.stdout)
    assert status["figure.usdz"][0] == "failed" and "died" in status["figure.usdz"][1]
    assert sum(s == "completed" for s, _ in status.values()) == 4  # the 4 BVH clips; the 3 broken fail on their own


def test_check_reports_without_writing(cli, library, tmp_path):
    before = sorted(p.name for p in library.rglob("*"))
    res = cli("check", library, "--junit", tmp_path / "j.xml")
    assert res.exit_code == 1 and "5 checked, 3 failed" in res.output
    assert any("infinite.bvh" in line and "finite" in line.split("infinite.bvh")[1] for line in res.output.splitlines())
    assert sorted(p.name for p in library.rglob("*")) == before


@pytest.mark.slow
def test_ctrl_c_stops_the_workers_and_leaves_no_partial_output(library, tmp_path):
    interrupt_a_batch(library, tmp_path, "--jobs", "2")
