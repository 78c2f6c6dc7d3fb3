"""The completion options and the method list are declared once: the CLI, the HTTP API and the Python API offer the same."""

import inspect

import pytest
from typer.main import get_command

from tweenkit.cli import app
from tweenkit.errors import UsageError
from tweenkit.methods import METHOD_NAMES
from tweenkit.options import FIELDS, CompletionOptions
from tweenkit.web.server import create_app


def form_fields(schema: dict, path: str) -> set[str]:
    """The fields of an endpoint's request body, its referenced models (allOf) included."""
    content = schema["paths"][path]["post"]["requestBody"]["content"]
    ref = next(iter(content.values()))["schema"]["$ref"]

    def fields(ref: str) -> set[str]:
        model = schema["components"]["schemas"][ref.rsplit("/", 1)[1]]
        own = set(model.get("properties", {}))
        return own.union(*(fields(part["$ref"]) for part in model.get("allOf", [])))

    return fields(ref)


def test_the_cli_the_http_api_and_python_take_the_same_completion_options():
    complete = get_command(app).commands["complete"]
    flags = {opt for p in complete.params for opt in p.opts}
    assert {f.flag for f in FIELDS.values()} <= flags
    schema = create_app().openapi()
    assert form_fields(schema, "/api/complete") - {"file", "path"} == set(FIELDS)
    assert form_fields(schema, "/api/sessions/{session_id}/generate") == set(FIELDS) - {"every", "context", "gap"} | {"poses"}
    assert set(FIELDS) <= set(inspect.signature(CompletionOptions.from_fields).parameters) | {
        f for f in CompletionOptions.__dataclass_fields__
    }


def test_every_surface_offers_the_same_methods(cli):
    from starlette.testclient import TestClient

    assert "auto" in METHOD_NAMES
    health = TestClient(create_app()).get("/api/health").json()
    assert health["methods"] == list(METHOD_NAMES)
    res = cli("complete", "x.bvh", "-o", "y.bvh", "--method", "nope")
    assert res.exit_code == 2 and f"choose from {', '.join(METHOD_NAMES)}" in res.output
    answer = TestClient(create_app()).post("/api/complete", data={"path": "x.bvh", "method": "nope"})
    assert answer.status_code == 400 and f"choose from {', '.join(METHOD_NAMES)}" in answer.json()["error"]
    for name in METHOD_NAMES:
        assert CompletionOptions(method=name).method == name


@pytest.mark.parametrize(
    "bad, message",
    [
        (dict(method="nope"), "unknown method"),
        (dict(fps=0.0), "--fps must be a positive number"),
        (dict(fps=float("nan")), "--fps must be a positive number"),
        (dict(smooth=-1), "--smooth"),
        (dict(runtime="tensorflow"), "unknown runtime"),
    ],
)
def test_options_are_validated_in_one_place(bad, message):
    with pytest.raises(UsageError, match=message):
        CompletionOptions(**bad)
