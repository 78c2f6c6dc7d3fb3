"""The HTTP API of ``tweenkit serve`` (FastAPI): complete an uploaded clip and get it back.

Endpoints (the OpenAPI page is at ``/docs``, the schema at ``/openapi.json``):

* ``GET /api/health``: the server's version, methods and limits.
* ``GET /``: the motion generator page (open a clip, edit its keys and key poses, generate, compare,
  undo, download).
* ``GET /api/files``: the clips under ``--root``.
* ``POST /api/sessions``: open a clip for the page (``file`` or ``path``, ``every``); ``POST
  /api/sessions/{id}/generate`` (JSON: ``keys``, ``method``, ``smooth``, ``foot_lock``, ``poses``); ``GET
  /api/sessions/{id}/results/{n}``: result n in the input's format, the report in the header.
* ``POST /api/complete``: multipart ``file`` (any format tweenkit reads; a .gltf must embed its
  buffers), or ``path`` (a file under the server's ``--root``), and form fields ``method``,
  ``every`` or ``keys``, ``fps``, ``smooth``, ``foot_lock``. The answer is the completed file in the input's
  format (same extension); the report is JSON in the ``X-Tweenkit-Report`` header.

A bad request or a bad file gets a 4xx JSON ``{"error": "..."}`` (400 bad options, 413 too
large, 422 unreadable file) and the server goes on serving. Each request works in its own
temporary folder; the TWTR model is loaded once per server process.

Work is bounded (:class:`WorkQueue`): ``workers`` requests are worked on at once, up to
``queue_depth`` more wait their turn in order, and past that a request gets 503 with
``Retry-After`` at once; ``/api/health`` states both limits. A request whose client has gone is
dropped if it has not started, and otherwise stops at its next stage (:mod:`tweenkit.cancel`).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.request
from collections.abc import Iterator
from contextlib import contextmanager
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Optional

import anyio
from fastapi import FastAPI, File, Form, HTTPException, Request, UploadFile
from fastapi.exceptions import RequestValidationError
from fastapi.openapi.docs import get_swagger_ui_html
from fastapi.responses import HTMLResponse, JSONResponse, Response
from fastapi.staticfiles import StaticFiles
from pydantic import BaseModel, create_model
from pydantic import Field as PydanticField
from starlette.exceptions import HTTPException as StarletteHTTPException

from tweenkit import cancel, formats
from tweenkit.errors import TweenkitError, UsageError
from tweenkit.methods import DEFAULT_METHOD, METHOD_NAMES
from tweenkit.options import FIELDS, CompletionOptions
from tweenkit.pipeline import complete as complete_file
from tweenkit.version import __version__
from tweenkit.web import MAX_UPLOAD_MB
from tweenkit.web.sessions import DEFAULT_EVERY, Session, Sessions
from tweenkit.web.viewer import page

QUEUE_DEPTH = 8  # requests that may wait for a worker; past them, 503
RETRY_AFTER_S = 2
WATCH_S = 0.2  # how often a request's connection is looked at while it waits or works
MAX_LISTED = 1000  # files /api/files lists under --root
REPORT_HEADER = "X-Tweenkit-Report"
MEDIA_TYPES = {
    "glb": "model/gltf-binary",
    "gltf": "model/gltf+json",
    "bvh": "text/plain",
    "usdz": "model/vnd.usdz+zip",
    "fbx": "application/octet-stream",
}


class WorkQueue:
    """At most ``workers`` jobs at once, ``depth`` more waiting in order, the rest refused with 503.
    Thread primitives, not the event loop's, so it holds whatever loop or thread a request comes on."""

    def __init__(self, workers: int, depth: int):
        if workers < 1 or depth < 0:
            raise UsageError(f"--workers must be at least 1 and --queue-depth at least 0 (got {workers} and {depth})")
        self.workers, self.depth = workers, depth
        self.admitted = 0  # running + waiting
        self.cancelled = 0  # requests stopped because their client went away
        self._count = threading.Lock()
        self._slots = threading.Semaphore(workers)

    async def run(self, request: Request, job: Any) -> Any:
        """``job()`` on a worker thread once one of the ``workers`` slots is free; 503 when the line is full."""
        with self._count:
            full = self.admitted >= self.workers + self.depth
            self.admitted += 0 if full else 1
        if full:
            raise HTTPException(
                503,
                f"busy: {self.workers} requests are being worked on and {self.depth} are waiting; try again shortly",
                headers={"Retry-After": str(RETRY_AFTER_S)},
            )

        gone = threading.Event()  # set when the client goes away: the work stops at its next stage

        def in_turn() -> Any:
            with self._slots:
                if gone.is_set():
                    raise HTTPException(499, "the client went away before its request was started")
                with cancel.watching(gone):
                    return job()

        async def watch() -> None:
            while not gone.is_set():
                if await request.is_disconnected():
                    gone.set()
                await anyio.sleep(WATCH_S)

        outcome: dict[str, Any] = {}
        try:
            async with anyio.create_task_group() as group:
                group.start_soon(watch)
                try:
                    outcome["value"] = await anyio.to_thread.run_sync(in_turn)
                except BaseException as e:  # raised again below, as itself rather than in a group
                    outcome["error"] = e
                finally:
                    group.cancel_scope.cancel()
        finally:
            with self._count:
                self.admitted -= 1
        if "error" in outcome:
            if getattr(outcome["error"], "status_code", None) == 499:
                with self._count:
                    self.cancelled += 1
            raise outcome["error"]
        return outcome["value"]

    def describe(self) -> dict[str, int]:
        return {"workers": self.workers, "queue_depth": self.depth, "in_flight": self.admitted, "cancelled": self.cancelled}


def create_app(
    root: Path | None = None,
    max_upload_mb: float = MAX_UPLOAD_MB,
    checkpoint: Path | None = None,
    runtime: str = "onnx",
    workers: int | None = None,
    queue_depth: int = QUEUE_DEPTH,
) -> FastAPI:
    """The FastAPI application. ``root``: the folder whose files ``path`` may name (None: uploads only);
    ``workers`` (default: the CPU count) and ``queue_depth`` bound the work in flight."""
    app = FastAPI(
        title="tweenkit",
        version=__version__,
        docs_url=None,
        redoc_url=None,
        description="Fill in the missing frames of skeletal animation (BVH, USD, glTF).",
    )
    app.mount("/static", StaticFiles(directory=str(resources.files("tweenkit") / "web" / "dist")), name="static")
    limit = int(max_upload_mb * 1024 * 1024)
    queue = WorkQueue(workers or os.cpu_count() or 1, queue_depth)

    @app.exception_handler(HTTPException)
    @app.exception_handler(StarletteHTTPException)  # the router's own: an unknown path, a wrong method
    async def http_error(_: Request, e: StarletteHTTPException) -> JSONResponse:
        return JSONResponse({"error": str(e.detail)}, status_code=e.status_code, headers=getattr(e, "headers", None))

    @app.exception_handler(RequestValidationError)
    async def invalid_request(_: Request, e: RequestValidationError) -> JSONResponse:
        return JSONResponse({"error": _invalid(e)}, status_code=400)

    app.openapi = lambda: _openapi(app)

    sessions = Sessions()
    _page_routes(app, root)
    _session_routes(app, sessions, queue, root, limit, checkpoint, runtime)
    _info_routes(app, queue, root, max_upload_mb)
    _complete_route(app, queue, root, limit, checkpoint, runtime)
    return app


def _page_routes(app: FastAPI, root: Path | None) -> None:
    """The generator page and the files it may open."""

    @app.get("/", include_in_schema=False)
    def index() -> HTMLResponse:
        return HTMLResponse(page("tweenkit motion generator", "generator", {}, panel=GENERATOR_PANEL))

    @app.get("/api/files")
    def files() -> dict[str, Any]:
        """The clips under the server's --root (the first MAX_LISTED), as paths ``path`` fields take."""
        if root is None:
            return {"root": None, "files": []}
        found = sorted(
            str(p.relative_to(root)) for p in root.rglob("*") if p.is_file() and formats.extension(p) in formats.READERS
        )
        return {"root": str(root), "files": found[:MAX_LISTED]}


def _session_routes(
    app: FastAPI, sessions: Sessions, queue: WorkQueue, root: Path | None, limit: int, checkpoint: Path | None, runtime: str
) -> None:
    """The generator's sessions: open a clip, generate from edited keys, download a result."""

    @app.post("/api/sessions")
    async def open_session(
        request: Request,
        file: Annotated[Optional[UploadFile], File(description="The clip (any format tweenkit reads).")] = None,
        path: Annotated[Optional[str], Form(description="Instead of a file: a path under the server's --root.")] = None,
        every: Annotated[int, Form(description="The first keys: every Nth frame, plus the last.")] = DEFAULT_EVERY,
        example: Annotated[
            bool, Form(description="Instead of a file: the bundled example (a walk's key poses, on cubic curves at 30 fps).")
        ] = False,
    ) -> dict[str, Any]:
        """Open a clip for editing: its local pose per frame and its first keys."""

        def job() -> dict[str, Any]:
            if example:
                return sessions.open_example().describe()
            work = Path(tempfile.mkdtemp(prefix="tweenkit-serve-"))
            try:
                source, name = _input(work, file, path, root, limit)
                return sessions.open(source, name, every).describe()
            except TweenkitError as e:
                raise _http_error(e, name_of(file, path)) from None
            finally:
                shutil.rmtree(work, ignore_errors=True)

        return await queue.run(request, job)

    @app.post("/api/sessions/{session_id}/generate")
    async def generate(session_id: str, body: GenerateRequest, request: Request) -> dict[str, Any]:
        """Complete the session's clip from these keys and key poses; the result is kept for download."""
        session = _session(sessions, session_id)

        def job() -> dict[str, Any]:
            try:
                fields = body.model_dump(exclude={"keys", "poses"})
                options = CompletionOptions.from_fields(**fields, checkpoint=checkpoint, runtime=runtime)
                return session.generate(body.keys, options, body.poses)
            except TweenkitError as e:
                raise _http_error(e, session.name) from None

        return await queue.run(request, job)

    @app.get(
        "/api/sessions/{session_id}/results/{index}",
        responses={200: {"description": f"The file; the report in {REPORT_HEADER}."}},
    )
    def download(session_id: str, index: int) -> Response:
        """Result ``index`` of the session, in the input's format."""
        session = _session(sessions, session_id)
        if not 0 <= index < len(session.results):
            raise HTTPException(404, f"{session.name}: no result {index} (this session has {len(session.results)})")
        work = Path(tempfile.mkdtemp(prefix="tweenkit-serve-"))
        try:
            out, report = session.download(index, work)
            return _file_answer(out.read_bytes(), out.name, report.to_json())
        except TweenkitError as e:
            raise _http_error(e, session.name) from None
        finally:
            shutil.rmtree(work, ignore_errors=True)


def _info_routes(app: FastAPI, queue: WorkQueue, root: Path | None, max_upload_mb: float) -> None:
    """The API page (Swagger UI from the package) and the health check."""

    @app.get("/docs", include_in_schema=False)
    def docs() -> HTMLResponse:  # Swagger UI from the package (npm's swagger-ui-dist), not from a CDN
        return get_swagger_ui_html(
            openapi_url="/openapi.json",
            title="tweenkit API",
            swagger_js_url="/static/swagger-ui-bundle.js",
            swagger_css_url="/static/swagger-ui.css",
            swagger_favicon_url="data:,",
        )

    @app.get("/api/health")
    def health() -> dict[str, Any]:
        """Liveness and what this server offers."""
        return {
            "status": "ok",
            "version": __version__,
            "methods": list(METHOD_NAMES),
            "formats": sorted(formats.READERS),
            "max_upload_mb": max_upload_mb,
            "root": str(root) if root else None,
            **queue.describe(),
        }


def _complete_route(app: FastAPI, queue: WorkQueue, root: Path | None, limit: int, checkpoint: Path | None, runtime: str) -> None:
    """POST /api/complete: one clip in, the completed clip out."""

    @app.post(
        "/api/complete",
        responses={
            200: {"description": f"The completed file; the report in the {REPORT_HEADER} header."},
            503: {"description": "Busy: the queue is full; try again after Retry-After seconds."},
        },
    )
    async def complete(
        request: Request,
        form: Annotated[CompleteForm, Form()],
        file: Annotated[Optional[UploadFile], File(description="The clip (any format tweenkit reads).")] = None,
        path: Annotated[Optional[str], Form(description="Instead of a file: a path under the server's --root.")] = None,
    ) -> Response:
        """Complete one clip from its keys and answer with the result in the same format."""

        def job() -> Response:
            work = Path(tempfile.mkdtemp(prefix="tweenkit-serve-"))
            try:
                options = CompletionOptions.from_fields(**form.model_dump(), checkpoint=checkpoint, runtime=runtime)
                source, name = _input(work, file, path, root, limit)
                out = work / f"out_{Path(name).name}"
                result = complete_file(source, out, options, force=True)
                data = out.read_bytes()
            except TweenkitError as e:
                raise _http_error(e, name_of(file, path)) from None
            finally:
                shutil.rmtree(work, ignore_errors=True)
            download = f"{Path(name).stem}_tweened{Path(name).suffix}"
            return _file_answer(data, download, {**result.to_json(), "input": name, "output": download})

        return await queue.run(request, job)


def _model(name: str, doc: str, fields: list[str], **more: Any) -> type[BaseModel]:
    """A request model with ``fields`` of :data:`tweenkit.options.FIELDS` (their types, defaults and help) and ``more``."""
    spec = {n: (FIELDS[n].type, PydanticField(FIELDS[n].default, description=FIELDS[n].help)) for n in fields}
    return create_model(name, __doc__=doc, **spec, **more)


# The form of POST /api/complete: every completion option a request may set.
CompleteForm = _model("CompleteForm", "How to complete the clip (the CLI's complete options).", list(FIELDS))
# What the generator page sends: the keys, edited key poses (frame -> one local rotation per joint,
# w first) and the completion options other than the key choices.
GenerateRequest = _model(
    "GenerateRequest",
    "The keys, edited key poses and how to complete the clip.",
    [n for n in FIELDS if n not in ("keys", "every", "context", "gap")],
    keys=(list[int], PydanticField(description="The key frames.")),
    poses=(
        dict[int, list[list[float]]],
        PydanticField(default_factory=dict, description="Edited key poses: frame -> one local rotation per joint, w first."),
    ),
)


def _session(sessions: Sessions, session_id: str) -> Session:
    try:
        return sessions.get(session_id)
    except KeyError:
        raise HTTPException(404, "no such session (the server keeps the newest few): open the clip again") from None


class ErrorAnswer(BaseModel):
    """Every error's body, whatever the endpoint and status."""

    error: str = PydanticField(description="What was wrong, naming the file (the client's name for it) or the field.")


ERRORS = {
    400: "Bad options: a field missing, of the wrong type or out of range, or malformed JSON.",
    404: "No such session, result or path under the server's root.",
    413: "The upload is larger than the server's limit.",
    422: "The file cannot be read.",
    503: "Busy: the queue is full; try again after Retry-After seconds.",
}


def _openapi(app: FastAPI) -> dict[str, Any]:
    """The schema, its error answers as they are: one ``ErrorAnswer`` shape for every 4xx and 503,
    not FastAPI's own 422 validation body (this server answers a bad field with 400)."""
    if app.openapi_schema:
        return app.openapi_schema
    from fastapi.openapi.utils import get_openapi

    schema = get_openapi(title=app.title, version=app.version, description=app.description, routes=app.routes)
    schema.setdefault("components", {}).setdefault("schemas", {})["ErrorAnswer"] = ErrorAnswer.model_json_schema()
    error = {"content": {"application/json": {"schema": {"$ref": "#/components/schemas/ErrorAnswer"}}}}
    for path, ops in schema["paths"].items():
        for op in ops.values():
            answers = op.setdefault("responses", {})
            answers.pop("422", None)
            codes = [400, 404, 413, 422, 503] if "requestBody" in op else [400, 404] if "{" in path else []
            for code in codes:
                answers[str(code)] = {"description": ERRORS[code], **error}
    for name in ("HTTPValidationError", "ValidationError"):
        schema["components"]["schemas"].pop(name, None)
    app.openapi_schema = schema
    return schema


def _invalid(e: RequestValidationError) -> str:
    """A request that does not fit the endpoint's fields, in one line naming each field as the API spells it."""
    parts = []
    for err in e.errors():
        where = [str(x) for x in err.get("loc", ()) if x not in ("body", "query", "path", "form")]
        if err.get("type") == "json_invalid":
            parts.append(f"the body is not valid JSON ({err.get('ctx', {}).get('error', 'malformed')})")
        else:
            got = f" (got {err['input']!r})" if "input" in err and not isinstance(err["input"], (dict, list)) else ""
            parts.append(f"{'.'.join(where) or 'the request'}: {err.get('msg', 'invalid')}{got}")
    return "; ".join(parts) or "the request does not fit this endpoint"


def _api_words(message: str) -> str:
    """A library message as the HTTP API's client reads it: the CLI's ``--foot-lock`` is the field ``foot_lock``."""
    return re.sub(r"--([a-z][a-z-]*)", lambda m: m[1].replace("-", "_") if m[1].replace("-", "_") in FIELDS else m[0], message)


def _http_error(e: TweenkitError, name: str) -> HTTPException:
    """A library error as a 4xx, named by the client's file name, not the server's temporary path
    (499, nginx's "client closed request", for work called off because its client went away)."""
    status = 499 if isinstance(e, cancel.Cancelled) else 400 if isinstance(e, UsageError) else 422
    return HTTPException(status, f"{name}: {_api_words(e.message)}")


def _file_answer(data: bytes, filename: str, report: dict[str, Any]) -> Response:
    """A file to download, with its report as compact JSON in the X-Tweenkit-Report header."""
    report = json.loads(json.dumps(report, default=str))
    return Response(
        data,
        media_type=MEDIA_TYPES.get(formats.extension(Path(filename)), "application/octet-stream"),
        headers={
            REPORT_HEADER: json.dumps(report, separators=(",", ":"), ensure_ascii=True),
            "Content-Disposition": f'attachment; filename="{_safe(filename)}"',
        },
    )


def name_of(file: UploadFile | None, path: str | None) -> str:
    """The name a request's clip goes by in messages, reports and the download: a ``path`` as given,
    an upload's file name made :func:`_safe`."""
    if file is None:
        return str(path)
    return _safe(Path(file.filename or "upload").name) or "upload"


def _safe(name: str) -> str:
    """Anything but letters, digits, '.', '-' and '_' made '_' (safe in a header and a path)."""
    return re.sub(r"[^A-Za-z0-9._-]", "_", name)


def _input(work: Path, file: UploadFile | None, path: str | None, root: Path | None, limit: int) -> tuple[Path, str]:
    """The request's clip as a file in ``work`` (an upload, size-checked) or under ``root``; and its name."""
    if (file is None) == (path is None):
        raise HTTPException(400, "send either a file or a path")
    if path is not None:
        if root is None:
            raise HTTPException(400, "this server was started without --root: upload the file instead")
        target = (root / path).resolve()
        if not target.is_relative_to(root.resolve()) or not target.is_file():
            raise HTTPException(404, f"{path}: no such file under the server's root")
        return target, path
    name = name_of(file, None)
    ext = formats.extension(Path(name))
    if ext not in formats.READERS:
        raise HTTPException(422, f"{name}: unsupported format {ext!r} (supported: {', '.join(sorted(formats.READERS))})")
    dest = work / f"in_{name}"
    size = 0
    with dest.open("wb") as f:
        while chunk := file.file.read(1 << 20):
            size += len(chunk)
            if size > limit:
                raise HTTPException(413, f"{name}: larger than this server's limit of {limit / 2**20:g} MB")
            f.write(chunk)
    return dest, name


def _generator_panel() -> str:
    """The generator's controls, its method menu every method there is, the default chosen."""
    html = (resources.files("tweenkit") / "web" / "generator.html").read_text(encoding="utf-8")
    menu = "".join(f"<option{' selected' if n == DEFAULT_METHOD else ''}>{n}</option>" for n in METHOD_NAMES)
    return html.replace('<select class="method"></select>', f'<select class="method">{menu}</select>')


GENERATOR_PANEL = _generator_panel()


@contextmanager
def started(
    *options: str, stderr: int | None = subprocess.DEVNULL, wait_s: float = 30.0
) -> Iterator[tuple[str, subprocess.Popen]]:
    """A ``tweenkit serve`` process on 127.0.0.1 and a free port, for scripts and tests: yields its
    URL (once ``/api/health`` answers) and the process, and stops it after the block."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    proc = subprocess.Popen(
        [sys.executable, "-m", "tweenkit.cli", "serve", "--port", str(port), *options], stderr=stderr, text=True
    )
    url = f"http://127.0.0.1:{port}"
    try:
        deadline = time.monotonic() + wait_s
        while True:
            try:
                urllib.request.urlopen(url + "/api/health", timeout=1)
                break
            except OSError:
                if time.monotonic() > deadline or proc.poll() is not None:
                    raise RuntimeError(f"tweenkit serve did not start on {url}") from None
                time.sleep(0.1)
        yield url, proc
    finally:
        proc.terminate()
        proc.wait(timeout=10)


def serve(host: str = "127.0.0.1", port: int = 8000, **options: Any) -> None:
    """Run the API with uvicorn until interrupted."""
    import uvicorn

    uvicorn.run(create_app(**options), host=host, port=port, log_level="warning")
