"""The code's shape: a thin CLI and small functions (the layers are import-linter's, in make lint)."""

import ast

from helpers import ROOT

PACKAGE = ROOT / "tweenkit"


def test_the_cli_module_is_thin():
    assert len((PACKAGE / "cli.py").read_text().splitlines()) <= 350


def test_no_function_in_the_package_is_over_80_lines():
    long = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.end_lineno - node.lineno + 1 > 80:
                long.append(f"{path.relative_to(ROOT)}:{node.lineno} {node.name} ({node.end_lineno - node.lineno + 1} lines)")
    assert not long, long


def test_help_shows_conventional_metavars(cli):
    for command in (
        ["complete"],
        ["convert"],
        ["retarget"],
        ["check"],
        ["view"],
        ["serve"],
        ["map", "suggest"],
        ["export", "lafan1"],
    ):
        res = cli(*command, "--help")
        assert res.exit_code == 0, res.output
        assert not any(t in res.output for t in ("<list[", "<str>", "<bool>", "<int>", "<float>", "Optional[")), (
            command,
            res.output,
        )
