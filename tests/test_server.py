"""The HTTP API of `tweenkit serve`: every format through POST /api/complete, bad uploads, concurrency."""

import json
import statistics
import time
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from fastapi.testclient import TestClient
from helpers import ASSETS, clip_report

from tweenkit import formats
from tweenkit.core import quat
from tweenkit.web.server import REPORT_HEADER, create_app, started

MIXAMO = ASSETS / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    root = tmp_path_factory.mktemp("root")
    (root / "walk.bvh").write_bytes(MIXAMO.read_bytes())
    return TestClient(create_app(root=root, max_upload_mb=4))


def post(client, path, **form):
    with open(path, "rb") as f:
        return client.post("/api/complete", files={"file": (path.name, f.read())}, data={k: str(v) for k, v in form.items()})


def read_answer(res, name: str, tmp_path):
    assert res.status_code == 200, res.text
    out = tmp_path / name
    out.write_bytes(res.content)
    return formats.load(out), json.loads(res.headers[REPORT_HEADER])


def test_health(client):
    res = client.get("/api/health")
    assert res.status_code == 200 and res.json()["status"] == "ok" and "twtr" in res.json()["methods"]
    assert "/api/complete" in client.get("/openapi.json").json()["paths"]


def test_a_bvh_upload_comes_back_completed_with_its_keys_exact(client, tmp_path):
    res = post(client, MIXAMO, method="slerp", every=10)
    done, report = read_answer(res, "walk_done.bvh", tmp_path)
    report = clip_report(report)
    src = formats.read(MIXAMO)
    keys = np.r_[np.arange(0, src.num_frames, 10), src.num_frames - 1]
    assert report["method"] == "slerp" and report["keys"] == len(np.unique(keys)) and report["input"] == MIXAMO.name
    assert np.array_equal(done.clips[0].rotations[keys], src.rotations[keys]) or np.allclose(
        done.clips[0].rotations[keys], src.rotations[keys], atol=1e-6
    )
    generated = np.setdiff1d(np.arange(src.num_frames), keys)
    assert not np.allclose(done.clips[0].rotations[generated], src.rotations[generated], atol=1e-6)  # new in-betweens
    assert res.headers["content-disposition"].endswith('_tweened.bvh"')


def test_foot_lock_is_a_form_field(client, tmp_path):
    plain = clip_report(read_answer(post(client, MIXAMO, method="slerp", every=15), "plain.bvh", tmp_path)[1])
    locked = clip_report(read_answer(post(client, MIXAMO, method="slerp", every=15, foot_lock="true"), "locked.bvh", tmp_path)[1])
    assert "foot_lock" not in plain and locked["foot_lock"]["frames_changed"] > 0
    assert locked["checks"]["foot_sliding"] < plain["checks"]["foot_sliding"]


@pytest.mark.parametrize(
    "asset, form",
    [
        ("gltf/Fox.glb", {"method": "slerp"}),
        ("gltf/CesiumMan_embedded.gltf", {"method": "slerp", "fps": 60}),
        ("usd/pixar_testUsdImagingGLSkeleton_skeleton.usda", {"method": "slerp", "fps": 48}),
        ("usd/RiggedFigure_usdwg.usdz", {"method": "slerp"}),
    ],
)
def test_each_format_round_trips_through_the_api(asset, form, client, tmp_path):
    path = ASSETS / asset
    doc, report = read_answer(post(client, path, **form), "out" + path.suffix, tmp_path)
    assert formats.extension(tmp_path / ("out" + path.suffix)) == formats.extension(path)
    assert len(doc.clips) == len(formats.load(path).clips) and all(np.all(np.isfinite(c.rotations)) for c in doc.clips)
    assert report["schema"] == "tweenkit.completion/1" and report["clips"] and all("checks" in c for c in report["clips"])


def test_twtr_by_path_under_the_root(client, tmp_path):
    res = client.post("/api/complete", data={"path": "walk.bvh", "method": "twtr", "every": "15"})
    report = clip_report(read_answer(res, "w.bvh", tmp_path)[1])
    assert report["method"] == "twtr" and report["retarget"]["map"]


@pytest.mark.parametrize(
    "upload, form, status, words",
    [
        (("broken.bvh", b"HIERARCHY\nROOT Hips\n{\n"), {"every": "5"}, 422, "broken.bvh"),
        (("clip.obj", b"v 0 0 0\n"), {}, 422, "unsupported format"),
        (("clip.fbx", b"Kaydara FBX Binary  \x00\x1a\x00"), {}, 422, "clip.fbx"),
        (("walk.bvh", None), {"every": "5", "method": "nope"}, 400, "unknown method"),
        (("big.bvh", b"0" * (5 * 2**20)), {"every": "5"}, 413, "limit"),
    ],
)
def test_bad_requests_get_a_json_error_and_the_next_one_succeeds(upload, form, status, words, client, tmp_path):
    name, data = upload
    res = client.post("/api/complete", files={"file": (name, data if data is not None else MIXAMO.read_bytes())}, data=form)
    assert res.status_code == status and words in res.json()["error"], res.text
    assert "/tmp/" not in res.json()["error"]  # the client's name, not the server's temporary path
    read_answer(post(client, MIXAMO, every=10), "after.bvh", tmp_path)


def test_an_fbx_upload_comes_back_as_fbx_with_its_keys_exact(client, tmp_path):
    source = ASSETS / "fbx" / "assimp__huesitos.fbx"
    res = post(client, source, every=10)
    done, report = read_answer(res, "huesitos_done.fbx", tmp_path)
    assert res.headers["content-disposition"].endswith('_tweened.fbx"')
    clip, original = done.clips[0], formats.read(source)
    keys = np.arange(0, original.num_frames, 10)
    assert np.degrees(quat.angle(clip.rotations[keys], original.rotations[keys])).max() < 0.01
    assert report["clips"][0]["method"] == "cubic"


def test_an_odd_upload_name_is_safe_in_the_answer(client, tmp_path):
    res = client.post("/api/complete", files={"file": ('wälk "1".bvh', MIXAMO.read_bytes())}, data={"every": "10"})
    _, report = read_answer(res, "odd.bvh", tmp_path)
    import re

    assert re.fullmatch(r"w_lk[A-Za-z0-9_]*\.bvh", report["input"]), report["input"]
    assert res.headers["content-disposition"] == f'attachment; filename="{report["input"][:-4]}_tweened.bvh"'


def test_a_path_outside_the_root_is_refused(client):
    res = client.post("/api/complete", data={"path": "../../etc/passwd", "every": "5"})
    assert res.status_code == 404 and "no such file" in res.json()["error"]


def test_twenty_concurrent_requests_on_a_300_frame_clip(tmp_path):
    client = TestClient(create_app(workers=2, queue_depth=18))  # room for all twenty: two at work, the rest in line
    clip = formats.read(MIXAMO)
    short = tmp_path / "short.bvh"
    formats.write(clip.frames(np.arange(min(300, clip.num_frames))), short)
    data = short.read_bytes()

    def one(_):
        start = time.perf_counter()
        res = client.post("/api/complete", files={"file": ("short.bvh", data)}, data={"every": "10", "method": "twtr"})
        return res.status_code, time.perf_counter() - start, res.content

    with ThreadPoolExecutor(20) as pool:
        results = list(pool.map(one, range(20)))
    assert all(code == 200 for code, _, _ in results)
    assert len({body for _, _, body in results}) == 1  # the same request gives the same file, whatever runs beside it
    print(f"20 concurrent TWTR requests: median {statistics.median(t for _, t, _ in results):.2f} s")


def test_past_the_queue_a_request_gets_503_with_retry_after_and_the_server_goes_on(monkeypatch, tmp_path):
    """One worker, one place in line: a third request at once is refused at once, not held."""
    import threading

    import tweenkit.web.server as server

    release, at_work = threading.Event(), threading.Semaphore(0)
    real = server.complete_file

    def held(*args, **kwargs):
        at_work.release()
        release.wait(30)
        return real(*args, **kwargs)

    monkeypatch.setattr(server, "complete_file", held)
    client = TestClient(create_app(workers=1, queue_depth=1))
    health = client.get("/api/health").json()
    assert (health["workers"], health["queue_depth"], health["in_flight"]) == (1, 1, 0)
    with ThreadPoolExecutor(2) as pool:
        first = pool.submit(post, client, MIXAMO, every=10)
        assert at_work.acquire(timeout=30)  # the first is at work
        second = pool.submit(post, client, MIXAMO, every=10)
        deadline = time.monotonic() + 10
        while client.get("/api/health").json()["in_flight"] < 2 and time.monotonic() < deadline:
            time.sleep(0.02)  # the second is in line
        busy = post(client, MIXAMO, every=10)
        assert busy.status_code == 503 and busy.headers["retry-after"] == "2" and "busy" in busy.json()["error"], busy.text
        release.set()
        for done in (first, second):
            read_answer(done.result(timeout=60), "queued.bvh", tmp_path)
    read_answer(post(client, MIXAMO, every=10), "after.bvh", tmp_path)  # and it goes on serving
    assert client.get("/api/health").json()["in_flight"] == 0


def test_an_unknown_method_is_named_before_the_missing_keys(client):
    res = client.post("/api/complete", files={"file": ("walk.bvh", MIXAMO.read_bytes())}, data={"method": "nope"})
    assert res.status_code == 400 and "unknown method 'nope'" in res.json()["error"] and "auto" in res.json()["error"], res.text


def test_tweenkit_serve_binds_localhost_and_answers():
    import subprocess
    import urllib.request

    from tweenkit.web.server import started

    with started(stderr=subprocess.PIPE) as (url, proc):
        health = json.loads(urllib.request.urlopen(url + "/api/health", timeout=5).read())
        assert health["status"] == "ok"
        docs = urllib.request.urlopen(url + "/docs", timeout=5).read().decode()
        assert "swagger" in docs.lower()
    assert url in proc.stderr.read()


def test_work_whose_client_went_away_is_stopped(tmp_path):
    """A long TWTR request whose client hangs up half a second in stops at its next stage: the server
    counts it as cancelled, frees its place and goes on serving."""
    import httpx2 as httpx

    clip = formats.read(MIXAMO)
    reps = 40  # about 30,000 frames: many seconds of TWTR on two cores
    long = clip.replace(
        rotations=np.tile(clip.rotations, (reps, 1, 1)),
        positions=np.tile(clip.positions, (reps, 1, 1)),
        meta=clip.meta.replace(bvh=None),
    )
    src = tmp_path / "long.bvh"
    formats.write(long, src)
    data = src.read_bytes()
    with started() as (url, _):
        with pytest.raises(httpx.TimeoutException):
            httpx.post(
                url + "/api/complete", files={"file": ("long.bvh", data)}, data={"every": "10", "method": "twtr"}, timeout=3.0
            )
        deadline = time.monotonic() + 120
        while (health := httpx.get(url + "/api/health").json())["in_flight"] and time.monotonic() < deadline:
            time.sleep(0.2)
        assert health["cancelled"] == 1 and health["in_flight"] == 0, health
        res = httpx.post(
            url + "/api/complete", files={"file": ("walk.bvh", MIXAMO.read_bytes())}, data={"every": "10"}, timeout=120
        )
        assert res.status_code == 200


def _session_id(client) -> str:
    res = client.post("/api/sessions", data={"example": "true"})
    assert res.status_code == 200, res.text
    return res.json()["id"]


BAD_REQUESTS = [
    # (what, method, path template, fill the path's ids, request keywords, status, words in the error)
    ("every not a number", "post", "/api/complete", False, {"data": {"every": "abc"}}, 400, "every:"),
    ("every out of range", "post", "/api/complete", False, {"data": {"every": "0"}}, 400, "every must be at least 1"),
    ("malformed JSON", "post", "/api/sessions/{session_id}/generate", True, {"content": b"{not json"}, 400, "not valid JSON"),
    ("keys missing", "post", "/api/sessions/{session_id}/generate", True, {"json": {"method": "slerp"}}, 400, "keys:"),
    ("no such result", "get", "/api/sessions/{session_id}/results/{index}", True, {}, 404, "no result 99"),
    ("no such session", "get", "/api/sessions/{session_id}/results/{index}", False, {}, 404, "no such session"),
    ("result not a number", "get", "/api/sessions/{session_id}/results/{index}", True, {"index": "x"}, 400, "index:"),
]


@pytest.mark.parametrize(
    "what, method, template, real, request_kw, status, words", BAD_REQUESTS, ids=[b[0] for b in BAD_REQUESTS]
)
def test_every_error_has_the_one_documented_shape_and_status(what, method, template, real, request_kw, status, words, client):
    """One error shape for every endpoint (``{"error": ...}``), field names as the API spells them
    (``every``, not ``--every``), and only the status codes the schema gives for that operation
    (a bad field was FastAPI's 422 ``{"detail": [...]}``, a missing result 400)."""
    kw = dict(request_kw)
    ids = {"session_id": _session_id(client) if real else "nope", "index": kw.pop("index", "99")}
    if "data" in kw:
        kw["files"] = {"file": ("walk.bvh", MIXAMO.read_bytes())}
    if "content" in kw:
        kw["headers"] = {"Content-Type": "application/json"}
    res = getattr(client, method)(template.format(**ids), **kw)
    assert res.status_code == status, (what, res.text)
    body = res.json()
    assert set(body) == {"error"} and isinstance(body["error"], str) and words in body["error"], body
    assert "--" not in body["error"], body  # no CLI flags on an HTTP form
    schema = client.get("/openapi.json").json()
    answer = schema["paths"][template][method]["responses"][str(status)]
    ref = answer["content"]["application/json"]["schema"]["$ref"].rsplit("/", 1)[1]
    assert set(schema["components"]["schemas"][ref]["required"]) == set(body)


def test_the_schema_documents_no_other_error_shape(client):
    schema = client.get("/openapi.json").json()
    assert "HTTPValidationError" not in schema["components"]["schemas"]
    for ops in schema["paths"].values():
        for op in ops.values():
            for code, answer in op["responses"].items():
                if code != "200":
                    assert answer["content"]["application/json"]["schema"]["$ref"].endswith("/ErrorAnswer"), (code, answer)
