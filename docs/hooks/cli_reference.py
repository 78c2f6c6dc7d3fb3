"""MkDocs hook: the CLI reference page, generated from the Typer app at every build.

``docs/cli.md`` holds the marker below; this replaces it with Typer's own Markdown for every
command and option (``typer.cli.get_docs_for_click``, the text ``--help`` prints), so the page
cannot drift from the code.
"""

from __future__ import annotations

MARKER = "<!-- cli-reference -->"


def reference() -> str:
    import typer
    from typer.cli import get_docs_for_click

    from tweenkit.cli import click_command

    text = get_docs_for_click(obj=click_command, ctx=typer.Context(click_command), name="tweenkit")
    return text.split("\n", 1)[1] if text.startswith("# ") else text  # the page has its own title


def on_page_markdown(markdown: str, page, config, files) -> str:
    return markdown.replace(MARKER, reference()) if MARKER in markdown else markdown
