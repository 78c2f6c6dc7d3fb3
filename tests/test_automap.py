"""Any humanoid, no map needed: the joint mapping found from the skeleton's shape, on real files."""

import zipfile

import numpy as np
import pytest
from helpers import ASSETS, ZIP, clip_report, need_shared, raw_block, split_names, validate

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.core.clip import Clip, Skeleton
from tweenkit.formats.bvh import parse_bvh
from tweenkit.retarget import auto_map, find_map, load_maps
from tweenkit.retarget.maps import plain_name

SHARED_FILES = sorted(
    p for d in ("bvh", "gltf", "usd") for p in (ASSETS / d).iterdir() if p.suffix in (".bvh", ".glb", ".gltf", ".usda", ".usdz")
)


def same_correspondence(clip, shipped) -> dict:
    found = auto_map(clip.skeleton, clip)
    assert found.up == shipped.up and found.found == "by shape"
    return {
        t: (found.joints.get(t), s) for t, s in shipped.joints.items() if plain_name(found.joints.get(t, "")) != plain_name(s)
    }


def test_auto_finds_the_shipped_maps_correspondence_on_every_shared_file_a_map_fits():
    checked = []
    for path in SHARED_FILES:
        try:
            clip = formats.read(path)
        except Exception:
            continue
        shipped = next((m for m in load_maps() if not m.missing(clip.skeleton)), None)
        if shipped is None:
            continue
        shipped = find_map(clip.skeleton)
        assert same_correspondence(clip, shipped) == {}, path.name
        checked.append((path.name, shipped.name))
    maps = {m for _, m in checked}
    assert (
        len(checked) >= 25 and {"mixamo", "cmu", "cmu-3dsmax", "cmu-daz", "biovision", "khronos-figure", "pixar-usdskel"} <= maps
    )


def test_auto_finds_the_bandai_namco_map():
    need_shared()
    with zipfile.ZipFile(ZIP) as z:
        for name in split_names("test")[::50]:
            clip = parse_bvh(z.read(f"Bandai-Namco-Research-Motiondataset-2/data/{name}.bvh").decode(), name)
            assert same_correspondence(clip, find_map(clip.skeleton)) == {}


@pytest.mark.parametrize(
    "file, reason",
    [
        ("gltf/Fox.glb", "quadruped"),
        ("bvh/ganimator_Elephant_idle1.bvh", "quadruped"),
        ("bvh/ganimator_Crabnew_Crab-dance-long.bvh", "no chest"),
    ],
)
def test_non_humanoids_are_refused_with_the_reason(file, reason, cli, tmp_path):
    out = tmp_path / ("o" + (ASSETS / file).suffix)
    res = cli("complete", ASSETS / file, "-o", out, "--method", "twtr", "--map", "auto", "--every", "10")
    assert res.exit_code == 1 and reason in res.output and len(res.output.strip().splitlines()) == 1 and not out.exists()
    res = cli(
        "complete", ASSETS / file, "-o", out, "--method", "twtr", "--every", "10"
    )  # no name fits either: the same reason, and the closest maps
    assert res.exit_code == 1 and reason in res.output and "closest maps" in res.output


def test_unnamed_cesiumman_gltf_completes_with_twtr(cli, tmp_path):
    src = ASSETS / "gltf" / "CesiumMan_embedded.gltf"
    out = tmp_path / "cesium.gltf"
    res = cli("-v", "complete", src, "-o", out, "--method", "twtr", "--json")
    assert res.exit_code == 0, res.output
    assert "retarget map: auto (by shape)" in res.stderr
    before, after = formats.read(src), formats.read(out)
    keys = np.searchsorted(after.frame_times, before.frame_times - 1e-6)
    assert np.abs(after.frame_times[keys] - before.frame_times).max() < 1e-5
    assert np.degrees(quat.angle(after.rotations[keys], before.rotations)).max() < 1e-3  # every key kept
    errors = validate(src, out)
    assert errors[out.name] <= errors[src.name]


def renamed(clip: Clip, prefix: str) -> Clip:
    """The same character with joint names no map knows (its own hierarchy, rest pose and motion); end
    markers stay marked, as naming schemes do (``_end``): a head top and a head are alike in shape."""
    sk = clip.skeleton
    names = [f"{prefix}{j:03d}" + ("_end" if n.lower().endswith("end") else "") for j, n in enumerate(sk.names)]
    return clip.replace(
        skeleton=Skeleton(names, sk.parents, sk.offsets, sk.rest_rotations, sk.end_sites), meta=clip.meta.replace(bvh=None)
    )


@pytest.mark.parametrize("file", ["bvh/ganimator_Joe_Walk-In-Circle.bvh", "bvh/cmu_01_01_assimp.bvh", "gltf/Soldier.glb"])
def test_characters_with_unseen_joint_names_complete_with_twtr(file, cli, tmp_path):
    clip = max(formats.load(ASSETS / file).clips, key=lambda c: c.num_frames)  # a glTF's longest animation
    if not clip.evenly_spaced():
        clip = clip.replace(times=None)  # as BVH will write it: frames at the clip's rate
    clip = clip.frames(slice(0, min(clip.num_frames, 400)))
    shipped = find_map(clip.skeleton)
    odd = renamed(clip, "jnt_")
    assert all(m.missing(odd.skeleton) for m in load_maps())  # no shipped map knows these names
    found = auto_map(odd.skeleton, odd)
    index = {plain_name(n): j for j, n in enumerate(clip.skeleton.names)}
    expected = {t: odd.skeleton.names[index[plain_name(s)]] for t, s in shipped.joints.items()}
    assert {t: found.joints.get(t) for t in expected} == expected
    src, out = tmp_path / "odd.bvh", tmp_path / "odd_done.bvh"
    formats.write(odd, src)
    res = cli("complete", src, "-o", out, "--method", "twtr", "--every", "10", "--json")
    assert res.exit_code == 0, res.output
    a, b = raw_block(src.read_text()), raw_block(out.read_text())
    keys = sorted(set(range(0, len(a), 10)) | {len(a) - 1})
    assert np.abs(a[keys] - b[keys]).max() < 1e-4 and np.abs(a - b).max() > 1e-3


def test_suggested_map_round_trips(cli, tmp_path):
    src = ASSETS / "gltf" / "CesiumMan_embedded.gltf"
    res = cli("map", "suggest", src)
    assert res.exit_code == 0 and "guessed from the geometry" in res.stdout
    old = cli("retarget", src, "--suggest-map")  # the old spelling: the same map, and a note
    assert old.exit_code == 0 and old.stdout.endswith(res.stdout) and "now: tweenkit map suggest" in old.output
    toml = tmp_path / "cesium.toml"
    toml.write_text(res.stdout)
    a, b = tmp_path / "auto.glb", tmp_path / "file.glb"
    assert cli("complete", src, "-o", a, "--method", "twtr", "--map", "auto").exit_code == 0
    assert cli("complete", src, "-o", b, "--method", "twtr", "--map", toml).exit_code == 0
    ca, cb = formats.read(a), formats.read(b)
    assert np.array_equal(ca.rotations, cb.rotations) and np.array_equal(ca.positions, cb.positions)


def test_foot_contacts_on_a_z_up_skeleton(cli, tmp_path):
    """The usd-wg CesiumMan's skeleton space is Z-up: its feet touch the ground along Z (it walks in place)."""
    res = cli(
        "complete",
        ASSETS / "usd" / "CesiumMan_usdwg.usdz",
        "-o",
        tmp_path / "c.usda",
        "--method",
        "slerp",
        "--every",
        "4",
        "--json",
    )
    assert res.exit_code == 0, res.output
    import json

    checks = clip_report(json.loads(res.stdout))["checks"]
    assert checks["foot_sliding_ground_truth"] > 1.0 and checks["foot_sliding"] > 1.0  # a treadmill walk slides at every contact


def _keys_kept(src, out) -> float:
    """The largest angle (degrees) between an input key and the output at its time."""
    before, after = formats.read(src), formats.read(out)
    keys = np.searchsorted(after.frame_times, before.frame_times - 1e-6)
    assert np.abs(after.frame_times[keys] - before.frame_times).max() < 1e-5
    return float(np.degrees(quat.angle(after.rotations[keys], before.rotations)).max())


BRAINSTEM_MISSING = {"Spine1", "Spine2", "Neck", "LeftShoulder", "RightShoulder"}  # and the hand of the arm without one


@pytest.mark.parametrize("as_usd", [False, True])
def test_brainstem_a_robot_lacking_joints_completes_with_twtr(as_usd, cli, tmp_path):
    """18 unnamed joints, no spine chain, one arm two joints long: mapped from what is there."""
    src = ASSETS / "gltf" / "BrainStem.glb"
    if as_usd:
        usd = tmp_path / "brainstem.usda"
        assert cli("convert", src, "-o", usd).exit_code == 0
        src = usd
    out = tmp_path / f"done{src.suffix}"
    res = cli("complete", src, "-o", out, "--method", "twtr", "--map", "auto", "--report", tmp_path / "r.json")
    assert res.exit_code == 0, res.output
    report = __import__("json").loads((tmp_path / "r.json").read_text())
    report = clip_report(report)
    missing = set(report["retarget"]["missing"])
    assert BRAINSTEM_MISSING <= missing and missing - BRAINSTEM_MISSING <= {"LeftHand", "RightHand"} and len(missing) == 6
    assert report["method"] == "twtr" and report["frames_generated"] > 0
    assert _keys_kept(src, out) < 1e-3


def without(clip: Clip, drop: set[str]) -> Clip:
    """The character with joints ``drop`` taken out of its hierarchy: their children hang from the nearest
    kept ancestor, at their rest offsets from it, and every kept joint keeps its global rotation."""
    sk = clip.skeleton
    keep = [j for j, n in enumerate(sk.names) if n not in drop]
    new = {j: i for i, j in enumerate(keep)}

    def kept_parent(j: int) -> int:
        p = sk.parents[j]
        while p >= 0 and p not in new:
            p = sk.parents[p]
        return p

    parents = np.array([new.get(kept_parent(j), -1) for j in keep])
    rest = sk.rest_pose().global_transforms()[1][0]
    offsets = np.array([rest[j] - rest[kept_parent(j)] if kept_parent(j) >= 0 else sk.offsets[j] for j in keep])
    grot, _ = clip.global_transforms()
    grot = grot[:, keep]
    local = grot.copy()
    child = parents >= 0
    local[:, child] = quat.mul(quat.conj(grot[:, parents[child]]), grot[:, child])
    pos = np.broadcast_to(offsets, (clip.num_frames, len(keep), 3)).copy()
    pos[:, 0] = clip.positions[:, keep[0]]
    skeleton = Skeleton([sk.names[j] for j in keep], parents, offsets)
    return Clip(skeleton, local, pos, fps=clip.fps, translated=clip.translated[keep])


def test_a_rig_without_toes_and_clavicles_completes_with_twtr(cli, tmp_path):
    clip = formats.read(ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh").frames(slice(0, 300))
    drop = {n for n in clip.skeleton.names if any(k in n for k in ("Toe", "Shoulder"))}
    assert len(drop) >= 4
    src, out = tmp_path / "no_toes.bvh", tmp_path / "no_toes_done.bvh"
    formats.write(without(clip, drop), src)
    res = cli("complete", src, "-o", out, "--method", "twtr", "--every", "10", "--report", tmp_path / "r.json")
    assert res.exit_code == 0, res.output
    report = clip_report(__import__("json").loads((tmp_path / "r.json").read_text()))
    assert report["retarget"]["found"] == "by shape"
    assert {"LeftToe", "RightToe", "LeftShoulder", "RightShoulder"} <= set(report["retarget"]["missing"])
    a, b = raw_block(src.read_text()), raw_block(out.read_text())
    keys = sorted(set(range(0, len(a), 10)) | {len(a) - 1})
    assert np.abs(a[keys] - b[keys]).max() < 1e-4 and np.abs(a - b).max() > 1e-3
