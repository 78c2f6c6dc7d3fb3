"""Every command's rendered ``--help``: the install extras it names read as the user types them
(Rich took ``[dask]`` for markup and printed ``needs tweenkit.``), and required options say so."""

import re

import pytest
import typer

from tweenkit.cli import app


def _commands(group=None, prefix=()):
    group = group or typer.main.get_command(app)
    for name, command in group.commands.items():
        if hasattr(command, "commands"):
            yield from _commands(command, (*prefix, name))
        else:
            yield (*prefix, name), command


COMMANDS = sorted(_commands())


@pytest.mark.parametrize("path", [p for p, _ in COMMANDS], ids=" ".join)
def test_help_names_the_extras_as_typed(path, cli):
    command = dict(COMMANDS)[path]
    res = cli(*path, "--help")
    assert res.exit_code == 0, res.output
    text = " ".join(res.output.split())  # Rich wraps and boxes: one line of words
    for extra in re.findall(r"needs tweenkit(\S*)", text):
        assert re.match(r"\[(train|dask)\]", extra), (path, extra)
    options = {o for p in command.params for o in getattr(p, "opts", [])}
    if "--runtime" in options:
        assert "tweenkit[train]" in text, path
    if "--scheduler" in options:
        assert "tweenkit[dask]" in text, path


def test_retarget_help_says_the_output_is_required(cli):
    text = " ".join(cli("retarget", "--help").output.replace("│", " ").split())
    entry = text[text.index("--output") :].split(" --")[0]  # the option's row, up to the next option
    assert "required" in entry.lower(), entry


def test_the_version_is_printed_and_carried_by_the_report_and_the_health_check(cli, tmp_path):
    import json

    from fastapi.testclient import TestClient
    from helpers import ASSETS

    from tweenkit.version import __version__
    from tweenkit.web.server import create_app

    res = cli("--version")
    assert res.exit_code == 0 and res.stdout.strip() == f"tweenkit {__version__}"
    done = cli("complete", ASSETS / "bvh" / "cmu_01_01_assimp.bvh", "-o", tmp_path / "a.bvh", "--every", "10", "--json")
    assert json.loads(done.stdout)["tweenkit"] == __version__
    assert TestClient(create_app()).get("/api/health").json()["version"] == __version__
