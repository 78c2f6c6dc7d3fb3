"""The motion generator page of `tweenkit serve`, driven in Debian's Chromium against a real server."""

import json
from pathlib import Path

import numpy as np
import pytest
from browser import open_page, screenshot
from helpers import ASSETS, clip_report

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.web.server import started

MIXAMO = ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    root = tmp_path_factory.mktemp("root")
    (root / "mocap").mkdir()
    (root / "mocap" / "walk.bvh").write_bytes(MIXAMO.read_bytes())
    with started("--root", str(root)) as (url, _):
        yield url


def open_clip(browser, server):
    page = open_page(browser, server + "/")
    page.locator("input.file").set_input_files(str(MIXAMO))
    page.wait_for_function(f"window.tweenkit.state.session?.name === '{MIXAMO.name}'")  # not the clip the page opened itself
    return page


def test_the_page_opens_on_the_first_clip_under_the_root(browser, server):
    page = open_page(browser, server + "/")
    page.wait_for_function("window.tweenkit.state.session !== null", timeout=30_000)
    assert page.evaluate("window.tweenkit.state.session.name") == "mocap/walk.bvh"
    assert (
        page.evaluate("window.tweenkit.player.views.length") >= 1 and page.locator(".root-file").input_value() == "mocap/walk.bvh"
    )
    assert not page.errors


def test_without_a_root_the_page_opens_on_the_bundled_example(browser):
    with started() as (url, _):
        page = open_page(browser, url + "/")
        page.wait_for_function("window.tweenkit.state.session !== null", timeout=30_000)
        s = page.evaluate(
            "({name: window.tweenkit.state.session.name, frames: window.tweenkit.state.session.frames, keys: window.tweenkit.state.keys})"
        )
        screenshot(page, "generator_example")
        assert not page.errors
    assert s["name"] == "walk_turn_left_keys.bvh" and s["frames"] == 161  # 17 keys at 3 fps, played at 30
    assert s["keys"] == list(range(0, 161, 10))


def go_to(page, frame: int) -> None:
    page.locator(".scrub").evaluate(f"el => {{ el.value = {frame}; el.dispatchEvent(new Event('input')); }}")


def download(page, tmp_path: Path, name: str):
    with page.expect_download() as info:
        page.locator("a.download").click()
    path = tmp_path / name
    info.value.save_as(path)
    return path


def generate(page, results: int) -> None:
    page.locator("button.generate").click()
    page.wait_for_function(f"window.tweenkit.state.results.length === {results}", timeout=60_000)


def test_remove_a_key_generate_and_download(browser, server, tmp_path):
    page = open_clip(browser, server)
    src = formats.read(MIXAMO)
    keys = page.evaluate("window.tweenkit.state.keys")
    assert keys == sorted(set(range(0, src.num_frames, 10)) | {src.num_frames - 1})
    go_to(page, 20)
    page.locator("button.remove-key").click()
    remaining = page.evaluate("window.tweenkit.state.keys")
    assert 20 not in remaining and len(remaining) == len(keys) - 1
    assert 20 not in [
        int(f) for f in page.locator('.key-marker[data-clip="0"]').evaluate_all("ms => ms.map(m => m.dataset.frame)")
    ]
    generate(page, 1)
    screenshot(page, "generator_result")
    out = download(page, tmp_path, "walk_tweened.bvh")
    done = formats.read(out)
    assert done.num_frames == src.num_frames
    assert np.allclose(done.rotations[remaining], src.rotations[remaining], atol=1e-9)  # the keys, exactly (6 decimals of text)
    assert np.allclose(done.positions[remaining], src.positions[remaining], atol=1e-6)
    between = np.setdiff1d(np.arange(src.num_frames), remaining)
    assert not np.allclose(done.rotations[between], src.rotations[between], atol=1e-4)  # new in-betweens
    assert not np.allclose(done.rotations[20], src.rotations[20], atol=1e-4)  # the removed key is generated now
    assert not page.errors


def test_copy_a_pose_compare_with_the_previous_result_and_undo(browser, server, tmp_path):
    page = open_clip(browser, server)
    generate(page, 1)
    go_to(page, 40)
    page.locator("input.copy-from").fill("0")
    page.locator("button.copy").click()
    generate(page, 2)
    assert page.locator(".clip-label").all_inner_texts()[1:] == [
        "result 2 (cubic)",
        "result 1 (cubic)",
    ]  # beside the previous one (the menu starts on the default method)
    screenshot(page, "generator_two_results")
    done = formats.read(download(page, tmp_path, "copied.bvh"))
    src = formats.read(MIXAMO)
    assert np.allclose(np.abs(np.sum(done.rotations[40] * src.rotations[0], axis=-1)), 1.0, atol=1e-6)  # frame 0's pose at key 40
    report = clip_report(
        json.loads(
            page.evaluate("fetch(document.querySelector('a.download').href).then(r => r.headers.get('X-Tweenkit-Report'))")
        )
    )
    assert report["method"] == "cubic" and report["output"] == "ganimator_Joe_Walk-In-Circle_tweened.bvh"
    page.locator("button.undo").click()  # the second generate
    page.locator("button.undo").click()  # the copied pose
    assert page.evaluate("[window.tweenkit.state.results.length, window.tweenkit.state.edits.size]") == [1, 0]


def test_the_gizmo_rotates_a_key_joint(browser, server, tmp_path):
    page = open_clip(browser, server)
    go_to(page, 30)
    page.locator("select.joint").select_option(label=formats.read(MIXAMO).skeleton.names[1])
    page.locator("button.gizmo").click()
    before = page.evaluate("window.tweenkit.player.screenPosition(0, 5)")
    # What a drag on the gizmo's ring does (three.js turns the handle and says objectChange): 40 degrees about a level axis.
    page.evaluate("window.tweenkit.turnHandle(1, 0, 0, 40)")
    after = page.evaluate("window.tweenkit.player.screenPosition(0, 5)")
    assert np.hypot(after["x"] - before["x"], after["y"] - before["y"]) > 3
    assert page.evaluate("window.tweenkit.state.edits.has(30)")
    screenshot(page, "generator_gizmo")
    generate(page, 1)
    done, src = formats.read(download(page, tmp_path, "turned.bvh")), formats.read(MIXAMO)
    turn = np.degrees(quat.angle(done.rotations[30, 1], src.rotations[30, 1]))
    assert abs(turn - 40) < 0.5, turn  # the key's joint turned by the gizmo's 40 degrees, in the file
    assert np.allclose(done.rotations[30, 2:], src.rotations[30, 2:], atol=1e-6)  # the joints below keep their own rotations


def test_a_clip_under_the_servers_root_opens_by_path_and_the_report_downloads(browser, server, tmp_path):
    page = open_page(browser, server + "/")
    page.wait_for_function("document.querySelector('.root-file').options.length > 1")
    page.locator("select.root-file").select_option("mocap/walk.bvh")
    page.wait_for_function("window.tweenkit.state.session !== null")
    assert page.evaluate("window.tweenkit.state.session.name") == "mocap/walk.bvh"
    page.locator("input.foot-lock").check()
    generate(page, 1)
    with page.expect_download() as info:
        page.locator("a.download-report").click()
    report = json.loads(Path(info.value.path()).read_text())
    assert report["method"] == "cubic" and report["checks"]["keyframe_error_deg"] == 0.0
    assert report["foot_lock"]["legs"] == 2 and report["foot_lock"]["frames_changed"] > 0  # the box asked for it


def test_the_api_page_needs_nothing_from_outside(browser, server):
    page = browser.new_page()
    outside = []
    page.on("request", lambda r: outside.append(r.url) if not r.url.startswith((server, "data:")) else None)
    page.goto(server + "/docs")
    page.wait_for_selector(".swagger-ui .opblock", timeout=20_000)
    assert "/api/complete" in page.locator(".swagger-ui").inner_text()
    assert not outside, outside
    screenshot(page, "api_docs")


def test_add_a_key_and_drag_one_along_the_timeline(browser, server):
    page = open_clip(browser, server)
    go_to(page, 15)
    page.locator("button.add-key").click()
    assert 15 in page.evaluate("window.tweenkit.state.keys")
    frames = page.evaluate("window.tweenkit.state.session.frames")
    marker = page.locator('.key-marker[data-clip="0"][data-frame="30"]')
    box, line = marker.bounding_box(), page.locator(".timeline").bounding_box()
    target = 34  # drag the key at 30 to 34
    x = line["x"] + target / (frames - 1) * line["width"]
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    page.mouse.move(x, box["y"] + box["height"] / 2, steps=5)
    page.mouse.up()
    keys = page.evaluate("window.tweenkit.state.keys")
    assert 30 not in keys and target in keys
    assert page.evaluate(f"window.tweenkit.state.edits.has({target})")  # the key took its pose along
    generate(page, 1)
    assert page.evaluate("window.tweenkit.state.results[0].report.keys") == len(keys)
