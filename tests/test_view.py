"""`tweenkit view` in a real browser: the page draws real clips, scrubs, marks keys, plays clips in sync."""

import numpy as np
import pytest
from browser import PIXELS, open_page, screenshot
from helpers import ASSETS

from tweenkit import formats

MIXAMO = ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"


@pytest.fixture(scope="module")
def variants_page(tmp_path_factory):
    from typer.testing import CliRunner

    from tweenkit.cli import app

    out = tmp_path_factory.mktemp("view") / "walk.html"
    res = CliRunner().invoke(
        app, ["view", str(MIXAMO), "--every", "10", "--methods", "slerp,twtr", "--smooth", "5", "-o", str(out)]
    )
    assert res.exit_code == 0, res.output
    return out


def changed(a, b) -> int:
    return int(np.count_nonzero(np.abs(np.asarray(a, dtype=int) - np.asarray(b, dtype=int)).sum(axis=-1) > 30))


def test_the_page_draws_the_clips(browser, variants_page):
    page = open_page(browser, variants_page.as_uri())
    page.wait_for_timeout(300)
    drawn = np.array(page.evaluate(PIXELS)).reshape(-1, 3)
    screenshot(page, "view_variants")
    labels = page.locator(".clip-label").all_inner_texts()
    assert labels == ["ground truth", "keys", "slerp", "twtr", "twtr smoothed (5)"]
    page.evaluate(
        "const p = window.tweenkit.player; p.views.forEach(v => { v.joints.visible = false; v.limbs.visible = false; }); p.dirty = true;"
    )
    page.wait_for_timeout(300)
    empty = np.array(page.evaluate(PIXELS)).reshape(-1, 3)
    assert changed(drawn, empty) > 50  # the skeletons and their shadows (sampled every 6th pixel)
    assert not page.errors


def test_scrubbing_moves_the_skeleton(browser, variants_page):
    page = open_page(browser, variants_page.as_uri())
    before = page.evaluate("window.tweenkit.player.screenPosition(0, 0)")
    pixels = page.evaluate(PIXELS)
    page.locator(".scrub").evaluate("el => { el.value = 300; el.dispatchEvent(new Event('input')); }")
    page.wait_for_timeout(200)
    after = page.evaluate("window.tweenkit.player.screenPosition(0, 0)")
    assert page.locator(".frame-label").inner_text().startswith("300 /")
    assert np.hypot(after["x"] - before["x"], after["y"] - before["y"]) > 5
    assert changed(np.reshape(pixels, (-1, 3)), np.reshape(page.evaluate(PIXELS), (-1, 3))) > 10
    screenshot(page, "view_frame_300")


def test_key_markers_sit_at_the_key_frames(browser, variants_page):
    page = open_page(browser, variants_page.as_uri())
    n = formats.read(MIXAMO).num_frames
    expected = sorted(set(range(0, n, 10)) | {n - 1})
    markers = page.locator('.key-marker[data-clip="2"]')
    frames = [int(f) for f in markers.evaluate_all("ms => ms.map(m => m.dataset.frame)")]
    assert frames == expected
    box = page.locator(".timeline").bounding_box()
    for k in (0, len(expected) // 2, len(expected) - 1):
        x = markers.nth(k).bounding_box()["x"] + 1  # the marker is 3 px wide, centred on its frame
        assert abs(x - (box["x"] + 1 + expected[k] / (n - 1) * (box["width"] - 2))) < 2.5


def test_two_clips_play_in_sync(browser, tmp_path):
    """The same walk as BVH and as glTF (another reader, another clock) stays on the same frame while playing."""
    from typer.testing import CliRunner

    from tweenkit.cli import app

    glb = tmp_path / "walk.glb"
    formats.write(formats.read(MIXAMO), glb)
    out = tmp_path / "two.html"
    res = CliRunner().invoke(app, ["view", str(MIXAMO), str(glb), "--gt", str(MIXAMO), "-o", str(out)])
    assert res.exit_code == 0, res.output
    page = open_page(browser, out.as_uri())
    page.locator(".play").click()
    page.wait_for_timeout(1000)
    page.locator(".play").click()
    frames = page.evaluate("window.tweenkit.player.currentFrames()")
    assert frames[0] > 5 and len(set(frames)) == 1, frames  # the same frame in every clip
    errors = page.evaluate("window.tweenkit.data.clips.map(c => c.error !== null)")
    assert errors == [True, True, True]
    screenshot(page, "view_two_clips")


RAF_RATE = """() => new Promise(r => { let n = 0; const t0 = performance.now(); const f = () => { n++;
  if (performance.now() - t0 < 1500) requestAnimationFrame(f); else r(n / ((performance.now() - t0) / 1000)); }; requestAnimationFrame(f); })"""


def test_a_10000_frame_clip_plays_in_real_time(browser, tmp_path):
    """Playback follows the clock (frame = elapsed x fps, whatever the render rate) and a frame's update
    costs the page a sliver of a 60 Hz frame; the render rates (software WebGL here) go to the artefacts."""
    import json

    from browser import ARTIFACTS

    from tweenkit.web import viewer

    clip = formats.read(MIXAMO)
    long = clip.frames(np.arange(10_000) % clip.num_frames)
    out = tmp_path / "long.html"
    out.write_text(viewer.view_page([viewer.ViewClip("10,000 frames", long, np.arange(0, 10_000, 10))]))
    page = open_page(browser, out.as_uri())
    assert page.evaluate("window.tweenkit.player.frames") == 10_000
    start = page.evaluate("performance.now()")
    page.locator(".play").click()
    page.wait_for_timeout(4000)  # time for the drawing scale to settle
    frame, now = page.evaluate("[window.tweenkit.player.frame, performance.now()]")
    expected = (now - start) / 1000 * clip.fps
    assert 0.7 * expected < frame < 1.1 * expected, (frame, expected)
    update_ms = page.evaluate("""(() => { const p = window.tweenkit.player; const t0 = performance.now();
        for (let i = 0; i < 2000; i++) p.setFrame((i * 4999) % 10000); return (performance.now() - t0) / 2000; })()""")
    assert update_ms < 2.0  # of 16.7 ms at 60 Hz
    figures = {
        "update_ms_per_frame": update_ms,
        "render_fps_1280x800": page.evaluate(RAF_RATE),
        "playback_fps_1280x800": page.evaluate("window.tweenkit.player.measured.rate"),
        "drawing_scale": page.evaluate("window.tweenkit.player.scale"),
    }
    blank = browser.new_page()
    figures["display_fps"] = blank.evaluate(RAF_RATE)
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    (ARTIFACTS / "playback_10000_frames.json").write_text(json.dumps(figures, indent=2))
    print(figures)


def test_report_html_shows_stills_across_the_longest_gap_and_the_plots(cli, tmp_path, browser):
    import re

    out, page_path = tmp_path / "walk.bvh", tmp_path / "walk.html"
    res = cli("complete", MIXAMO, "-o", out, "--keys", "0,20,60,100,120", "--method", "slerp", "--report-html", page_path)
    assert res.exit_code == 0, res.output
    text = page_path.read_text()
    heads = re.findall(r"<th>(\d+)( \(key\))?</th>", text)
    assert [int(f) for f, _ in heads][0] == 20 and [int(f) for f, _ in heads][-1] == 60  # the longest gap, 20 to 60
    assert [bool(k) for _, k in heads] == [True] + [False] * (len(heads) - 2) + [True]
    rows = re.findall(r'<tr><th style="color:[^"]+">([a-z ]+)</th>', text)
    assert rows == ["ground truth", "keys", "output"] and text.count('<svg width="120"') == 3 * len(heads)
    assert "per-frame joint position error" in text and text.count("ground contact as bands") >= 2  # both feet at least
    page = browser.new_page()
    page.goto(page_path.as_uri())
    assert page.locator("table svg line").count() > 3 * len(heads) * 10  # the bones are drawn
    screenshot(page, "report_html")


def test_a_gltf_skinned_mesh_follows_the_clip_as_three_js_plays_the_file(browser, cli, tmp_path):
    """The page drives CesiumMan's skinned mesh from the clip tweenkit read; three.js's own
    AnimationMixer playing the file's animation must put every bone in the same place."""
    out = tmp_path / "cesium.html"
    assert cli("view", ASSETS / "gltf" / "CesiumMan_embedded.gltf", "-o", out).exit_code == 0
    page = open_page(browser, out.as_uri())
    assert page.evaluate("window.tweenkit.player.views.map(v => !!v.mesh)") == [True]
    gaps = page.evaluate("""async () => {
        const t = window.tweenkit, p = t.player, v = p.views[0], THREE = t.THREE;
        const ref = await t.loadMesh(t.decodeBytes(t.data.meshes[0]));
        const byNode = new Map(); let i = 0; ref.scene.traverse(o => { if (ref.nodes[i] !== undefined) byNode.set(ref.nodes[i], o); i++; });
        const mixer = new THREE.AnimationMixer(ref.scene); mixer.clipAction(ref.animations[0]).play();
        const gaps = [];
        for (const f of [0, 12, 30]) {
          p.setFrame(f); mixer.setTime(f / v.clip.fps); ref.scene.updateMatrixWorld(true);
          const a = new THREE.Vector3(), b = new THREE.Vector3(), qa = new THREE.Quaternion(), qb = new THREE.Quaternion(), s = new THREE.Vector3();
          v.meshBones.forEach((bone, j) => { if (!bone) return;
            bone.matrixWorld.decompose(a, qa, s); byNode.get(v.clip.nodes[j]).matrixWorld.decompose(b, qb, s);
            gaps.push([a.sub(v.offset).distanceTo(b), qa.angleTo(qb)]); });
        }
        return gaps; }""")
    assert len(gaps) > 30
    assert max(g[0] for g in gaps) < 2e-3 and max(g[1] for g in gaps) < 5e-3, max(gaps)  # metres; radians (0.3 degrees)
    screenshot(page, "view_skinned_mesh")


def test_a_gltf_clip_is_shown_y_up_whatever_its_shape_suggests(monkeypatch):
    """glTF is Y up by its spec: the page shows its clips as they are, even where the shape-based
    map would call the rig Z up (Fox's Run), and the report measures foot heights along Y."""
    import base64

    from tweenkit.core.clip import forward_kinematics
    from tweenkit.report import completion
    from tweenkit.report.completion import feet_and_up
    from tweenkit.web.viewer import ViewClip, clip_data

    for clip in formats.load(ASSETS / "gltf" / "Fox.glb").clips:
        monkeypatch.setattr(completion, "_RIGS", {})  # each clip judged on itself (Run's shape alone says Z up)
        assert clip.meta.up == "Y" and feet_and_up(clip)[1] == 1
        shown = clip_data(ViewClip(clip.meta.name, clip, np.zeros(0, dtype=np.int64)), "#000")
        pos = np.frombuffer(base64.b64decode(shown["positions"]), "<f4").reshape(clip.num_frames, -1, 3)
        expected = forward_kinematics(clip.rotations, clip.positions, clip.skeleton.parents)[1] / 100
        assert np.allclose(pos, expected, atol=1e-4)


def _drawn_height(page) -> float:
    """The share of the canvas's height the joints of every clip span at the current frame."""
    return page.evaluate("""(() => { const p = window.tweenkit.player; let lo = Infinity, hi = -Infinity;
        p.views.forEach((v, c) => { for (let j = 0; j < v.clip.joints; j++) { const y = p.screenPosition(c, j).y; lo = Math.min(lo, y); hi = Math.max(hi, y); } });
        return (hi - lo) / p.canvas.clientHeight; })()""")


def test_the_first_frame_frames_the_characters_and_keeps_them_framed_on_resize(browser, tmp_path):
    """`view walk.bvh --every 15`: five characters side by side (ground truth, keys, slerp, cubic, twtr)
    fill at least 0.45 of the canvas's height (four filled half; they once filled a seventh, far down a
    long grid), and still do after the window changes shape."""
    from typer.testing import CliRunner

    from tweenkit.cli import app

    out = tmp_path / "walk15.html"
    res = CliRunner().invoke(app, ["view", str(MIXAMO), "--every", "15", "-o", str(out)])
    assert res.exit_code == 0, res.output
    page = open_page(browser, out.as_uri())
    page.wait_for_timeout(300)
    assert page.evaluate("window.tweenkit.player.views.length") == 5  # ground truth, keys, slerp, cubic, twtr
    assert _drawn_height(page) >= 0.45, _drawn_height(page)
    for width, height in ((900, 900), (1600, 700)):
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(300)
        share = _drawn_height(page)
        assert 0.25 <= share <= 1.0, (width, height, share)  # all five in view, none lost off the edge
    screenshot(page, "view_framed")
    assert not page.errors


# Where each clip of the page is on the canvas now, as shares of its width and height: three.js's own
# bounds of the posed, skinned mesh where there is one, else the joints; and the rig's height (metres,
# the joints' largest extent at the first frame) beside the joint spheres' radius.
IN_VIEW = """(() => { const t = window.tweenkit, p = t.player, THREE = t.THREE, f = Math.floor(p.frame);
  return p.views.map((v) => { const box = new THREE.Box3(), q = new THREE.Vector3(), rig = new THREE.Box3();
    if (v.mesh) { v.mesh.updateMatrixWorld(true); box.setFromObject(v.mesh, true); }
    else for (let j = 0; j < v.clip.joints; j++) box.expandByPoint(v.joint(f, j, q));
    for (let j = 0; j < v.clip.joints; j++) { const i = j * 3, c = v.clip.positions; rig.expandByPoint(q.set(c[i], c[i + 1], c[i + 2])); }
    const size = rig.getSize(new THREE.Vector3()), xs = [], ys = [];
    for (const x of [box.min.x, box.max.x]) for (const y of [box.min.y, box.max.y]) for (const z of [box.min.z, box.max.z]) {
      const s = new THREE.Vector3(x, y, z).project(p.camera); xs.push((s.x + 1) / 2); ys.push((1 - s.y) / 2); }
    return { left: Math.min(...xs), right: Math.max(...xs), top: Math.min(...ys), bottom: Math.max(...ys),
             radius: v.jointRadius, height: Math.max(size.x, size.y, size.z), mesh: !!v.mesh }; }); })()"""


@pytest.mark.parametrize(
    "asset",
    [
        "bvh/xia_neutral_01_000.bvh",
        "gltf/Soldier.glb",
        "gltf/CesiumMan_embedded.gltf",
        "fbx/ufbx__maya_kenney_character_7700_binary.fbx",
        "usd/CesiumMan_usdwg.usdz",
    ],
)
def test_joints_are_sized_to_the_rig_and_the_whole_character_is_in_view(asset, browser, cli, tmp_path):
    """The 24-unit Xia and the 17.5-unit Soldier were clumps of 2.5 cm balls that hid the mesh;
    CesiumMan's head was cut off at the top. Joints are 1.2% of the rig's height now, and the
    whole character (the skinned mesh where there is one) is inside the canvas at the first frame."""
    out = tmp_path / "page.html"
    assert cli("view", ASSETS / asset, "-o", out).exit_code == 0
    page = open_page(browser, out.as_uri())
    page.wait_for_timeout(300)
    for view in page.evaluate(IN_VIEW):
        assert 0.008 <= view["radius"] / view["height"] <= 0.02, view
        assert view["left"] >= 0 and view["right"] <= 1 and view["top"] >= 0 and view["bottom"] <= 1, view
        assert view["mesh"] == (not asset.startswith("bvh/")), view  # USD's and FBX's characters too
    screenshot(page, "view_sized_" + asset.split("/")[1].split(".")[0])
    assert not page.errors


def test_a_draco_compressed_gltf_is_drawn_with_its_mesh(browser, cli, tmp_path):
    """BrainStem.glb is Draco-compressed: the page was white, 0 / 0 frames, with three.js asking
    for a DRACOLoader. three.js's Draco decoder (from npm) now comes inside the page."""
    out = tmp_path / "brainstem.html"
    assert cli("view", ASSETS / "gltf" / "BrainStem.glb", "-o", out).exit_code == 0
    page = open_page(browser, out.as_uri())
    page.wait_for_timeout(500)
    assert page.locator(".frame-label").inner_text() != "0 / 0"
    assert page.evaluate("window.tweenkit.player.views.map(v => !!v.mesh)") == [True]
    assert page.evaluate("window.tweenkit.notes") == [] and not page.locator(".notes").is_visible()
    drawn = np.array(page.evaluate(PIXELS)).reshape(-1, 3)
    page.evaluate("const p = window.tweenkit.player; p.views[0].mesh.visible = false; p.dirty = true;")
    page.wait_for_timeout(300)
    assert changed(drawn, np.array(page.evaluate(PIXELS)).reshape(-1, 3)) > 200  # the mesh's own pixels
    screenshot(page, "view_draco")
    assert not page.errors


def test_a_mesh_that_cannot_be_drawn_leaves_the_skeleton_and_says_why(browser, tmp_path):
    """Never a blank page: a glTF three.js cannot parse leaves its clip drawn as a skeleton, with the reason on the page."""
    from tweenkit.web import viewer

    clip = formats.load(ASSETS / "gltf" / "CesiumMan_embedded.gltf").clips[0]
    shown = viewer.ViewClip("cesium", clip, np.zeros(0, dtype=np.int64), mesh=viewer.Mesh(b"not a glTF", [0]))
    out = tmp_path / "broken.html"
    out.write_text(viewer.view_page([shown]))
    page = open_page(browser, out.as_uri())
    assert page.evaluate("window.tweenkit.player.views.map(v => !!v.mesh)") == [False]
    assert "skinned mesh is not drawn" in page.locator(".notes").inner_text()
    assert page.locator(".frame-label").inner_text() == f"0 / {clip.num_frames - 1}"


def test_view_of_a_non_humanoid_shows_the_baselines_and_says_why_twtr_is_missing(browser, cli, tmp_path, monkeypatch):
    from tweenkit import retarget

    monkeypatch.setattr(retarget, "_CACHE", {})  # the map found from the shape is judged on the clip read first
    out = tmp_path / "fox.html"
    res = cli("view", ASSETS / "gltf" / "Fox.glb", "--every", "5", "-o", out)
    assert res.exit_code == 0, res.output
    assert "twtr is not shown" in res.stderr and "no retarget map fits" in res.stderr
    page = open_page(browser, out.as_uri())
    assert page.locator(".clip-label").all_inner_texts() == ["ground truth", "keys", "slerp", "cubic"]
    assert "twtr is not shown" in page.locator(".notes").inner_text()


def test_report_stills_of_the_bundled_example_show_the_body_not_its_placement_root(cli, tmp_path):
    """`complete --report-html` on the bundled walk: each still was one diagonal line, from
    joint_Root at the origin to the body walking away, the body a speck at one end. Now every still
    is the body, centred in its cell, at least half the cell tall, with no bone across the cell."""
    import re

    from tweenkit.report.html import CELL

    page_path = tmp_path / "ex.html"
    res = cli(
        "complete", "examples/walk_turn_left_keys.bvh", "-o", tmp_path / "ex.bvh", "--fps", "30", "--report-html", page_path
    )
    assert res.exit_code == 0, res.output
    stills = re.findall(r'<svg width="120" height="120">(.*?)</svg>', page_path.read_text())
    assert stills
    for still in stills:
        lines = np.array(re.findall(r'x1="([-\d.]+)" y1="([-\d.]+)" x2="([-\d.]+)" y2="([-\d.]+)"', still), dtype=float)
        xs, ys = lines[:, [0, 2]], lines[:, [1, 3]]
        assert xs.min() >= 0 and xs.max() <= CELL and ys.min() >= 0 and ys.max() <= CELL
        assert abs((xs.min() + xs.max()) / 2 - CELL / 2) < 2  # centred
        assert np.ptp(ys) > 0.5 * CELL  # the body fills the cell's height
        assert np.hypot(lines[:, 2] - lines[:, 0], lines[:, 3] - lines[:, 1]).max() < 0.5 * CELL  # no bone across it
