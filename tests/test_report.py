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
    assert set(reports[0]) == set(reports[1]) == {"schema", "tweenkit", "input", "output", "key_spec", "source", "clips"}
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


def test_bone_length_drift_is_the_largest_stretch_of_a_rigid_bone_between_the_keys(bandai_clips):
    """The check compares every generated frame's bones with their lengths at the keys (worked out
    from the same blocks of global positions as the rest of the report): the figure straight from
    the definition, and a forearm stretched by 3 % in four generated frames shows as 0.03."""
    import numpy as np

    from tweenkit import formats
    from tweenkit.core import metrics
    from tweenkit.report.completion import completion_report

    clip = formats.read(bandai_clips[2])
    keys = np.arange(0, clip.num_frames, 10)
    generated = np.setdiff1d(np.arange(clip.num_frames), keys)

    def by_definition(c):
        _, pos = c.global_transforms()
        lengths = metrics.bone_lengths(pos, c.skeleton.parents)
        return metrics.bone_length_drift(lengths[generated], *metrics.rigid_bones(lengths[keys]))

    hand = clip.skeleton.names.index("Hand_L")
    positions = clip.positions.copy()
    positions[generated[5:9], hand] *= 1.03
    stretched = clip.replace(positions=positions)
    for c in (clip, stretched):
        assert abs(completion_report(c, keys, generated, None)["checks"]["bone_length_drift"] - by_definition(c)) < 1e-6
    assert abs(by_definition(stretched) - 0.03) < 1e-4
