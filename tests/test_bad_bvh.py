"""Bad BVH files: impossible numbers and channels, very deep chains: a clean one-line error, or a correct output."""

import pytest
from helpers import TINY, one_error_line

from tweenkit import formats


def test_infinite_bvh_offset_is_refused(cli, tmp_path):
    src = tmp_path / "inf.bvh"
    src.write_text(TINY.replace("OFFSET 0 -1.5e1 0", "OFFSET 0 -1e999 0"))
    one_error_line(cli("complete", src, "-o", tmp_path / "o.bvh", "--every", "1"), 1, "not finite")


def test_a_joint_chain_thousands_deep(cli, tmp_path):
    depth = 3000
    lines = [
        "HIERARCHY",
        "ROOT j0",
        "{",
        "OFFSET 0 0 0",
        "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation",
    ]
    for j in range(1, depth):
        lines += [f"JOINT j{j}", "{", "OFFSET 0 1 0", "CHANNELS 3 Zrotation Xrotation Yrotation"]
    lines += ["End Site", "{", "OFFSET 0 1 0", "}"] + ["}"] * depth
    row = " ".join(["0"] * (6 + 3 * (depth - 1)))
    lines += ["MOTION", "Frames: 3", "Frame Time: 0.0333333", row, row, row]
    src = tmp_path / "deep.bvh"
    src.write_text("\n".join(lines) + "\n")
    res = cli("complete", src, "-o", tmp_path / "deep_out.bvh", "--every", "2", "--method", "slerp")
    assert res.exit_code == 0, res.output
    assert formats.read(tmp_path / "deep_out.bvh").skeleton.num_joints == depth


def test_a_bvh_joint_with_four_rotation_channels(cli, tmp_path):
    src = tmp_path / "four.bvh"
    src.write_text(
        TINY.replace("CHANNELS 3 Xrotation Zrotation Yrotation", "CHANNELS 4 Xrotation Zrotation Yrotation Xrotation").replace(
            "5 6 7\n", "5 6 7 8\n"
        )
    )
    one_error_line(cli("complete", src, "-o", tmp_path / "o.bvh", "--every", "1"), 1, str(src), "'Leg' lists a channel twice")


@pytest.mark.parametrize(
    "old, new, words",
    [
        ("Frame Time: 0.0333333", "Frame Time: 1e309", ("line 18", "Frame Time 1e309", "not a plausible rate")),
        (
            "Frame Time: 0.0333333",
            "Frame Time: 1e-300",
            ("line 18", "not a plausible rate"),
        ),  # 1e300 fps: the report's jerk overflowed
        (
            "OFFSET 0 -10 0",
            "OFFSET -1e309 0.000015 -0.001136",
            ("line 12", "'-1e309' is not finite"),
        ),  # an End Site's: it was written back as -inf
        ("OFFSET 0 -1.5e1 0", "OFFSET 0 nan 0", ("line 8", "'nan' is not finite")),
        ("1.5e0 2 3 -10 20 190 5 6 7", "1.5e0 2 3 -10 20 1e309 5 6 7", ("frame 1", "'1e309' is not finite")),
        ("1.5e0 2 3 -10 20 190 5 6 7", "1.5e0 2 3 -10 20 1e300 5 6 7", ("frame 1", "'1e300'", "beyond any pose's values")),
    ],
)
def test_bvh_numbers_that_are_not_finite_or_plausible(old, new, words, cli, tmp_path):
    src = tmp_path / "bad.bvh"
    src.write_text(TINY.replace(old, new))
    out = tmp_path / "o.bvh"
    one_error_line(cli("complete", src, "-o", out, "--every", "1"), 1, str(src), *words)
    assert not out.exists()
