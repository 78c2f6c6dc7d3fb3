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
    """`view walk.bvh --every 15`: four characters side by side fill at least half the canvas's height
    (they once filled a seventh, far down a long grid), and still do after the window changes shape."""
    from typer.testing import CliRunner

    from tweenkit.cli import app

    out = tmp_path / "walk15.html"
    res = CliRunner().invoke(app, ["view", str(MIXAMO), "--every", "15", "-o", str(out)])
    assert res.exit_code == 0, res.output
    page = open_page(browser, out.as_uri())
    page.wait_for_timeout(300)
    assert page.evaluate("window.tweenkit.player.views.length") == 4
    assert _drawn_height(page) >= 0.5, _drawn_height(page)
    for width, height in ((900, 900), (1600, 700)):
        page.set_viewport_size({"width": width, "height": height})
        page.wait_for_timeout(300)
        share = _drawn_height(page)
        assert 0.3 <= share <= 1.0, (width, height, share)  # all of them in view, none lost off the edge
    screenshot(page, "view_framed")
    assert not page.errors
