"""Bad USD stages: malformed skeletons, impossible rates, missing rest transforms: a clean one-line error, or a correct output."""

from pathlib import Path

import numpy as np
import pytest
from helpers import ASSETS, one_error_line

from tweenkit import formats


def test_a_stage_with_zero_time_codes_per_second(cli, tmp_path):
    text = (ASSETS / "usd" / "pixar_testUsdImagingGLSkeleton_skeleton.usda").read_text()
    src = tmp_path / "zero.usda"
    src.write_text(text.replace("#usda 1.0\n(", "#usda 1.0\n(\n    timeCodesPerSecond = 0", 1))
    one_error_line(cli("complete", src, "-o", tmp_path / "o.usda", "--method", "slerp"), 1, "timeCodesPerSecond")


def test_a_usd_rate_past_any_motions_is_refused(cli, tmp_path):
    text = (ASSETS / "usd" / "pixar_testUsdImagingGLSkeleton_skeleton.usda").read_text()
    src = tmp_path / "fast.usda"
    src.write_text(text.replace("#usda 1.0\n(", "#usda 1.0\n(\n    timeCodesPerSecond = 1e300", 1))
    one_error_line(
        cli("complete", src, "-o", tmp_path / "o.usda", "--method", "slerp"), 1, str(src), "frames per second", "not plausible"
    )


ARM = ASSETS / "usd" / "pixar_skinnedArm.usda"  # Shoulder/Elbow/Hand, the Elbow animated


def usd_variant(tmp_path: Path, old: str, new: str) -> Path:
    text = ARM.read_text()
    assert old in text
    out = tmp_path / "arm.usda"
    out.write_text(text.replace(old, new, 1))
    return out


REST = """        uniform matrix4d[] restTransforms = [
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,0,1)),
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1)),
            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1))
        ]"""


@pytest.mark.parametrize(
    "old, new, words",
    [
        (REST, REST.replace("(0,0,2,1))\n        ]", "(0,inf,2,1))\n        ]"), ("rest transforms", "not finite")),
        (
            REST,
            REST.replace(",\n            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,2,1))\n        ]", "\n        ]"),
            ("2 restTransforms for 3 joints",),
        ),
        ("half3[] scales = [(1,1,1)]", "half3[] scales = [(70000,1,1)]", ("'Elbow'", "scales are zero or not finite")),
        ("float3[] translations = [(0,0,2)]", "float3[] translations = [(0,inf,2)]", ("translations", "not finite")),
        (
            "rel skel:animationSource = </Model/Skel/Anim>",
            "rel skel:animationSource = </Model/Skel/Nowhere>",
            ("animationSource points to /Model/Skel/Nowhere",),
        ),
        (
            'uniform token[] joints = ["Shoulder/Elbow"]',
            'uniform token[] joints = ["Shoulder/Elbow", "Shoulder/Elbow/Hand"]',
            ("translations has 1 entries for 2 joints",),
        ),
    ],
)
def test_malformed_usd_skeletons(old, new, words, cli, tmp_path):
    src = usd_variant(tmp_path, old, new)
    out = tmp_path / "out.usda"
    one_error_line(cli("complete", src, "-o", out, "--method", "slerp", "--every", "1"), 1, str(src), *words)
    assert not out.exists()


def test_a_usd_skeleton_without_rest_transforms_rests_in_its_bind_pose(cli, tmp_path):
    src = usd_variant(tmp_path, REST, "")
    out = tmp_path / "out.usda"
    assert cli("complete", src, "-o", out, "--method", "slerp", "--fps", "24").exit_code == 0
    with_rest, without = formats.read(ARM), formats.read(src)
    assert np.allclose(with_rest.skeleton.offsets, without.skeleton.offsets)
    assert np.allclose(with_rest.positions, without.positions) and np.allclose(with_rest.rotations, without.rotations)
    assert formats.read(out).num_frames > without.num_frames


def test_a_usd_skeleton_with_a_joint_its_animation_leaves_out(cli, tmp_path):
    src = usd_variant(
        tmp_path,
        'uniform token[] joints = ["Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand"]',
        'uniform token[] joints = ["Shoulder", "Shoulder/Elbow", "Shoulder/Elbow/Hand", "Shoulder/Elbow/Hand/Tip"]',
    )
    text = src.read_text()
    text = text.replace(
        "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,4,1)) \n",
        "((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,4,1)),\n((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,5,1))\n",
    )
    text = text.replace("(0,0,2,1))\n        ]", "(0,0,2,1)),\n            ((1,0,0,0),(0,1,0,0),(0,0,1,0),(0,0,1,1))\n        ]")
    src.write_text(text)
    out = tmp_path / "out.usda"
    assert cli("complete", src, "-o", out, "--method", "slerp", "--fps", "24").exit_code == 0
    done = formats.read(out)
    assert done.skeleton.num_joints == 4 and np.allclose(done.positions[:, 3], [0, 0, 1])  # the Tip stays at rest
