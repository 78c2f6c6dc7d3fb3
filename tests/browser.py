"""Driving Debian's Chromium headless with Playwright: the browser tests' helpers (the ``browser`` fixture is in conftest)."""

import shutil
from pathlib import Path

ARTIFACTS = Path(__file__).resolve().parents[1] / "build" / "test-artifacts"  # screenshots kept after the run
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Software WebGL (SwiftShader) on a machine with no GPU; no background traffic on a closed network.
ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-gl=angle",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--no-first-run",
    "--disable-sync",
]


def open_page(browser, url: str):
    """A 1280x800 page at ``url``, with the page's own errors collected in ``page.errors``."""
    page = browser.new_page(viewport={"width": 1280, "height": 800})
    page.errors = []
    page.on("pageerror", lambda e: page.errors.append(str(e)))
    page.goto(url)
    page.wait_for_function("window.tweenkit && window.tweenkit.player")
    return page


def screenshot(page, name: str) -> Path:
    ARTIFACTS.mkdir(parents=True, exist_ok=True)
    path = ARTIFACTS / f"{name}.png"
    page.screenshot(path=str(path))
    return path


# The stage's pixels, RGB of every 6th pixel of every 6th row (the canvas keeps its drawing buffer).
PIXELS = """() => { const s = document.querySelector('canvas.stage'); const c = document.createElement('canvas');
  c.width = s.width; c.height = s.height; const g = c.getContext('2d'); g.drawImage(s, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data; const out = [];
  for (let y = 0; y < c.height; y += 6) for (let x = 0; x < c.width; x += 6) { const i = 4 * (y * c.width + x); out.push(d[i], d[i + 1], d[i + 2]); }
  return out; }"""
