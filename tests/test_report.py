"""The completion report: one documented, versioned shape for a file of one clip and a file of many."""

import json
import re

from helpers import ASSETS, ROOT

from tweenkit.report.records import SCHEMA

ALWAYS = {"name", "method", "frames", "keys", "frames_generated", "fps", "seconds", "checks"}


def documented_fields() -> set[str]:
    """Every name in backticks in docs/report.md's tables (the fields, and the checks under ``checks``)."""
    text = (ROOT / "docs" / "report.md").read_text()
    return {name for row in re.findall(r"^\|.*$", text, re.M) for name in re.findall(r"`([a-z0-9_]+)`", row)}


def test_one_clip_and_many_clips_share_the_documented_schema(cli, bandai_clips, tmp_path):
    one = cli("complete", bandai_clips[0], "-o", tmp_path / "one.bvh", "--every", "10", "--method", "twtr", "--json")
    many = cli("complete", ASSETS / "gltf" / "Fox.glb", "-o", tmp_path / "fox.glb", "--json")
    assert one.exit_code == 0 and many.exit_code == 0, one.output + many.output
    reports = [json.loads(one.stdout), json.loads(many.stdout)]
    assert [len(r["clips"]) for r in reports] == [1, 3]
    assert set(reports[0]) == set(reports[1]) == {"schema", "input", "output", "key_spec", "source", "clips"}
    assert reports[0]["schema"] == reports[1]["schema"] == SCHEMA == "tweenkit.completion/1"
    documented = documented_fields()
    for report in reports:
        for clip in report["clips"]:
            assert ALWAYS <= set(clip)
            assert set(clip) <= documented, set(clip) - documented
            assert set(clip["checks"]) <= documented
    assert reports[0]["clips"][0]["name"] is None and all(c["name"] for c in reports[1]["clips"])
    assert {"l2p", "retarget", "heldout_check"} <= set(reports[0]["clips"][0])  # dense input: accuracy; TWTR: retargeting


def test_the_report_file_and_the_json_are_the_same_document(cli, bandai_clips, tmp_path):
    res = cli("complete", bandai_clips[1], "-o", tmp_path / "o.bvh", "--every", "15", "--json", "--report", tmp_path / "r.json")
    printed, written = json.loads(res.stdout), json.loads((tmp_path / "r.json").read_text())
    for doc in (printed, written):
        doc["clips"][0].pop("seconds")
    assert printed == written
