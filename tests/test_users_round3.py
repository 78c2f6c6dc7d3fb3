"""What users hit, round 3 (issue #46): each finding as the user met it, on today's files."""

import json
import re
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS, SHARED, gltf_variant, one_error_line

from tweenkit import formats

STUDIOS = SHARED / "data" / "studios-dev.zip"


def _check_error(res, *words: str) -> None:
    """``check`` failed the file (exit 1): its error line names it, with ``words``."""
    assert res.exit_code == 1, res.output
    line = next(ln for ln in res.output.splitlines() if ln.startswith("error: "))
    assert all(w in line for w in words), line


def _tweenkit(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tweenkit.cli", *map(str, args)], capture_output=True, text=True, timeout=120)


@pytest.mark.parametrize(
    "asset, method, keys",
    [
        ("gltf/Fox.glb", "auto", "0,5000"),
        ("gltf/CesiumMan_embedded.gltf", "twtr", "0,5000"),
        ("bvh/ganimator_Joe_Walk-In-Circle.bvh", "auto", "0,99999"),
    ],
)
def test_a_clean_error_with_twtr_or_auto_exits_2_every_time(asset, method, keys, tmp_path):
    """The error was printed, then in 3-10 runs of 5-10 'terminate called without an active exception'
    and exit 134: the thread preloading ONNX Runtime was still starting when the process exited."""
    for _ in range(8):
        res = _tweenkit("complete", ASSETS / asset, "-o", tmp_path / f"x{Path(asset).suffix}", "--method", method, "--keys", keys)
        assert res.returncode == 2, (res.returncode, res.stderr[-300:])
        assert "out of range" in res.stderr and "terminate" not in res.stderr and "Traceback" not in res.stderr


@pytest.mark.parametrize(
    "gate, words",
    [
        ("foot_slidng>0", "no report figure is called 'foot_slidng'"),
        ("foot_sliding=>1", "expected FIGURE OP NUMBER"),
        ("foot_sliding>abc", "expected FIGURE OP NUMBER"),
        ("checks.jerkk<5", "no report figure is called 'checks.jerkk'"),
    ],
)
def test_a_gate_that_names_no_figure_or_no_number_is_a_usage_error_before_any_file_runs(gate, words, cli, tmp_path):
    """A misspelt gate passed every file (exit 0, 'ok'); now exit 2 naming the known figures, and nothing written."""
    out = tmp_path / "out.bvh"
    res = cli("complete", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", out, "--every", "10", "--fail-on", gate)
    one_error_line(res, 2, words)
    assert not out.exists()
    if "no report figure" in words:
        assert "foot_sliding" in res.output and "position_error" in res.output  # the names it knows
    ok = cli("complete", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", out, "--every", "10", "--fail-on", "foot_sliding>1e9")
    assert ok.exit_code == 0, ok.output


def test_every_gate_figure_is_one_a_report_carries():
    """The list gates are checked against is the report's own: each name is found in a real report
    (checks in every one; accuracy where there is ground truth; the self-check where it ran)."""
    from tweenkit.core.keys import KeySpec
    from tweenkit.options import CompletionOptions
    from tweenkit.pipeline import complete_clip
    from tweenkit.report.records import FIGURES, figure

    clip = formats.read(ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh")
    dense = complete_clip(clip, CompletionOptions(KeySpec(every=10), "twtr", foot_lock=True)).report.to_json()
    keys = clip.frames(np.arange(0, 700, 10)).replace(times=None, fps=6.0, meta=clip.meta.replace(bvh=None, keyed=True))
    sparse = complete_clip(keys, CompletionOptions(KeySpec(), "twtr", fps=30)).report.to_json()  # a key-only file
    found = {name for name in FIGURES if figure(dense, name) is not None or figure(sparse, name) is not None}
    assert found == set(FIGURES), set(FIGURES) - found


def _rotation_accessor(doc: dict) -> dict:
    anim = doc["animations"][0]
    channel = next(c for c in anim["channels"] if c["target"]["path"] == "rotation")
    return doc["accessors"][anim["samplers"][channel["sampler"]]["output"]]


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda d: _rotation_accessor(d).__setitem__("componentType", 5125), ("(rotation) has componentType 5125", "not allow")),
        (lambda d: _rotation_accessor(d).update(componentType=5122, normalized=False), ("componentType 5122 (not normalized)",)),
        (
            lambda d: d["animations"][0]["channels"][0]["target"].__setitem__("node", 12345),
            ("targets node 12345", "does not have"),
        ),
    ],
)
def test_gltf_fields_the_spec_forbids_are_errors_naming_the_field(change, words, cli, tmp_path):
    """A rotation accessor of UNSIGNED_INT was read (one joint's rotations off by up to 0.27 in |dot|),
    a channel targeting node 12345 dropped silently: both passed `check`."""
    src = gltf_variant(tmp_path, change, "variant.gltf")
    _check_error(cli("check", src), "variant.gltf", *words)
    one_error_line(cli("complete", src, "-o", tmp_path / "o.glb", "--every", "5"), 1, *words)


USD_ARM = ASSETS / "usd" / "pixar_skinnedArm.usda"


def test_usd_joints_whose_parents_are_not_joints_are_an_error(cli, tmp_path):
    """Joints naming a parent path that is not a joint became extra roots, and TWTR 'succeeded'."""
    text = USD_ARM.read_text()
    assert '"Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand"' in text
    src = tmp_path / "arm.usda"
    src.write_text(
        text.replace('"Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand"', '"Shoulder", "Arm/Elbow", "Arm/Elbow/Hand"')
    )
    _check_error(cli("check", src), "arm.usda", "'Arm/Elbow'", "parent 'Arm'", "not one of its joints")


def test_usd_messages_name_the_array_and_the_transform_that_are_wrong(cli, tmp_path):
    """A translations array of the wrong length said '31 rotations for 31 joints'; a NaN transform on
    the SkelRoot read with --world said 'LinAlgError: SVD did not converge'."""
    text = USD_ARM.read_text()
    assert "float3[] translations = [(0,0,2)]" in text and '{\n    def Skeleton "Skel"' in text
    long = tmp_path / "long.usda"
    long.write_text(text.replace("float3[] translations = [(0,0,2)]", "float3[] translations = [(0,0,2), (0,0,3)]"))
    _check_error(cli("check", long), "long.usda", "translations has 2 entries for 1 joints")
    nan = tmp_path / "nan.usda"
    placed = '{\n    double3 xformOp:translate = (nan, 0, 0)\n    uniform token[] xformOpOrder = ["xformOp:translate"]\n    def Skeleton "Skel"'
    nan.write_text(text.replace('{\n    def Skeleton "Skel"', placed))
    _check_error(cli("check", nan, "--world"), "nan.usda", "local-to-world transform", "not finite")


def test_a_bvh_with_one_row_more_than_its_frames_is_read_with_a_warning(cli, tmp_path):
    """Some exporters write one row more than they count (the shared Boxing_Toes: 3069 for 3070):
    read, and said on stderr and in the report; fewer rows than the header stays an error."""
    text = (ASSETS / "bvh" / "xia_neutral_01_000.bvh").read_text()
    frames = int(re.search(r"Frames:\s*(\d+)", text).group(1))
    extra = tmp_path / "extra.bvh"
    extra.write_text(re.sub(r"Frames:\s*\d+", f"Frames: {frames - 1}", text, count=1))
    res = cli("convert", extra, "-o", tmp_path / "o.bvh", "--json")
    assert res.exit_code == 0, res.output
    assert f"warning: {extra}: Frames: says {frames - 1}, the MOTION block holds {frames} rows" in res.stderr
    assert json.loads(res.stdout)["source"]["warnings"] == [
        f"Frames: says {frames - 1}, the MOTION block holds {frames} rows: all {frames} read"
    ]
    assert formats.read(tmp_path / "o.bvh").num_frames == frames
    res = cli("check", extra, "--json")
    assert res.exit_code == 0 and json.loads(res.stdout)["files"][0]["report"]["warnings"], res.output
    assert cli("check", extra, "--strict").exit_code == 1
    fewer = tmp_path / "fewer.bvh"
    fewer.write_text(re.sub(r"Frames:\s*\d+", f"Frames: {frames + 1}", text, count=1))
    _check_error(cli("check", fewer), "truncated")


def test_check_passes_real_mocap_whose_fingers_flip_and_says_so(cli):
    """`check` failed 8 of 34 shared assets on captured thumbs turning 176 degrees between frames:
    a joint flip is a warning, reported, failing only with --strict."""
    flips = ASSETS / "bvh" / "cmu_131_01_3dsmax.bvh"
    res = cli("check", flips)
    assert res.exit_code == 0, res.output
    assert re.search(r"warning: .*cmu_131_01_3dsmax.bvh: joint RThumb turns \d+ degrees", res.stderr)
    _check_error(cli("check", flips, "--strict"), "RThumb turns")
    assert "90 degrees" in " ".join(cli("check", "--help").output.split())  # the thresholds are in --help
    broken = cli("check", ASSETS / "bvh")
    assert broken.exit_code == 0, broken.output  # every shared BVH asset reads and passes


def test_bad_map_and_checkpoint_values_are_usage_errors(cli, tmp_path):
    src = ASSETS / "bvh" / "cmu_01_01_assimp.bvh"
    one_error_line(
        cli("complete", src, "-o", tmp_path / "a.bvh", "--every", "10", "--map", "nosuchmap"),
        2,
        "no retarget map called 'nosuchmap'",
    )
    one_error_line(
        cli("complete", src, "-o", tmp_path / "a.bvh", "--every", "10", "--map", tmp_path / "none.toml"),
        2,
        "no such retarget map file",
    )
    one_error_line(cli("retarget", src, "-o", tmp_path / "r.bvh", "--map", "nosuchmap"), 2, "no retarget map called")
    one_error_line(
        cli("complete", src, "-o", tmp_path / "a.bvh", "--every", "10", "--method", "twtr", "--checkpoint", tmp_path / "nowhere"),
        2,
        "no such checkpoint",
    )
    assert not list(tmp_path.glob("*.bvh"))


def test_writing_into_a_folder_that_does_not_exist_creates_it_and_says_so(cli, tmp_path):
    out = tmp_path / "new" / "deeper" / "a.glb"
    res = cli("convert", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", out)
    assert res.exit_code == 0 and out.exists()
    assert f"note: created the folder {out.parent}" in res.stderr
    again = cli("convert", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", out, "--force")
    assert "created the folder" not in again.stderr


def test_completing_a_file_whose_every_frame_is_a_key_says_nothing_was_generated(cli, tmp_path):
    res = cli("complete", ASSETS / "gltf" / "Soldier.glb", "-o", tmp_path / "s.glb", "--json")
    assert res.exit_code == 0, res.output
    assert "nothing generated: every frame is a key" in res.stderr
    clips = json.loads(res.stdout)["clips"]
    assert all(c["frames_generated"] == 0 and any("nothing generated" in n for n in c["notes"]) for c in clips)


def test_a_gltf_output_names_the_bin_written_beside_it(cli, tmp_path):
    res = cli("convert", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", tmp_path / "c.gltf")
    assert res.exit_code == 0 and (tmp_path / "c.bin").exists()
    assert re.search(r"-> .*c\.gltf \([\d.]+ kB\) \+ .*c\.bin \([\d.]+ MB\)", res.stderr), res.stderr


def test_paths_are_printed_as_typed_not_resolved_through_links(cli, tmp_path):
    link = tmp_path / "link.bvh"
    link.symlink_to(ASSETS / "bvh" / "cmu_01_01_assimp.bvh")
    res = cli("complete", link, "-o", tmp_path / "out.bvh", "--every", "10", "--fail-on", "foot_sliding>1e9")
    assert res.exit_code == 0 and f"ok: {link}" in res.stderr and "cmu_01_01_assimp" not in res.stderr, res.stderr


def test_a_rig_whose_shoulders_coincide_maps_its_arms_on_their_own_sides():
    """ofxBvh's Vicon rig has identical left and right shoulder offsets: `map suggest` crossed the arms
    (LeftArm to RightArm) while the legs came out right. The side is decided further down the arm."""
    from tweenkit.retarget import auto_map

    with zipfile.ZipFile(STUDIOS) as z:
        clip = formats.bvh.parse_bvh(z.read("clips/ofxbvh_vicon.bvh"), "ofxbvh_vicon.bvh")
    names = clip.skeleton.names
    found = auto_map(clip.skeleton, clip).joints
    for side in ("Left", "Right"):
        for joint in ("Arm", "ForeArm", "Hand", "UpLeg", "Foot"):
            assert found[side + joint].startswith(side), (side + joint, found[side + joint])
    assert names.index(found["LeftArm"]) != names.index(found["RightArm"])


def test_a_rig_whose_arms_nothing_tells_apart_is_refused():
    """Arms that sit on top of each other in every frame, with names that do not say: refused with
    the reason, never mapped crossed."""
    from tweenkit.errors import RetargetError
    from tweenkit.retarget.auto import _arms_left_first

    poses = np.zeros((3, 4, 3))
    poses[:, 0] = [10.0, 0.0, 0.0]  # the hips apart, the arms' joints not
    legs = [{"UpLeg": 0}, {"UpLeg": 1}]
    arms = [{"Arm": 2, "ForeArm": 2, "Hand": 2}, {"Arm": 3, "ForeArm": 3, "Hand": 3}]

    class Rig:
        names = ["a", "b", "armA", "armB"]

    with pytest.raises(RetargetError, match="cannot tell the left arm from the right"):
        _arms_left_first(Rig(), [poses], legs, arms, 100.0)


def test_the_generators_method_menu_offers_every_method_with_the_default_chosen():
    """The motion generator's menu lacked cubic: it is made from the methods there are now."""
    from tweenkit.methods import DEFAULT_METHOD, METHOD_NAMES
    from tweenkit.web.server import GENERATOR_PANEL

    menu = re.search(r'<select class="method">(.*?)</select>', GENERATOR_PANEL).group(1)
    assert re.findall(r"<option[^>]*>([a-z]+)</option>", menu) == list(METHOD_NAMES)
    assert f"<option selected>{DEFAULT_METHOD}</option>" in menu
