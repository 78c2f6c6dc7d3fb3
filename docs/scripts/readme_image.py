"""The README's picture: a real walk's keys and its completions side by side in ``tweenkit view``.

Run: .venv/bin/python docs/scripts/readme_image.py [-o docs/images/readme.png]
Writes ``tweenkit view`` of a Bandai-Namco-style walk (the shared ganimator Joe walk) with keys
every 20 frames and SLERP / cubic / TWTR beside the ground truth, opens it in Debian's Chromium
(Playwright, as the browser tests do), moves to the middle of the first gap and takes a screenshot.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
CLIP = ROOT.parent / "shared" / "assets" / "bvh" / "ganimator_Joe_Walk-In-Circle.bvh"
sys.path.insert(0, str(ROOT / "tests"))


def main() -> None:
    from browser import ARGS, CHROMIUM  # the browser tests' Chromium settings (software WebGL)
    from playwright.sync_api import sync_playwright

    ap = argparse.ArgumentParser()
    ap.add_argument("-o", "--output", type=Path, default=ROOT / "docs" / "images" / "readme.png")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        page_file = Path(tmp) / "page.html"
        view = [
            sys.executable,
            "-m",
            "tweenkit.cli",
            "view",
            str(CLIP),
            "--every",
            "20",
            "--methods",
            "slerp,cubic,twtr",
            "-o",
            str(page_file),
        ]
        subprocess.run(view, check=True)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
            page = browser.new_page(viewport={"width": 1400, "height": 700})
            page.goto(page_file.as_uri())
            page.wait_for_function("window.tweenkit && window.tweenkit.player")
            page.evaluate("const p = window.tweenkit.player; p.pause(); p.setFrame(10);")
            page.wait_for_timeout(800)
            page.screenshot(path=str(args.output))
            browser.close()
    print(args.output)


if __name__ == "__main__":
    main()
