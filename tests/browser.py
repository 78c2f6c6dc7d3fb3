"""Driving Debian's Chromium headless with Playwright (the browser tests' shared fixture and helpers)."""
import os
import shutil
from pathlib import Path

import pytest

ARTIFACTS = Path(__file__).resolve().parents[1] / "build" / "test-artifacts"  # screenshots kept after the run
CHROMIUM = shutil.which("chromium") or "/usr/bin/chromium"
# Software WebGL (SwiftShader) on a machine with no GPU; no background traffic on a closed network.
ARGS = ["--no-sandbox", "--disable-gpu", "--use-gl=angle", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--disable-background-networking", "--disable-component-update", "--no-first-run", "--disable-sync"]


@pytest.fixture(scope="module")
def browser():
    """A headless Chromium, or a skip where none is installed (CI sets TWEENKIT_REQUIRE_BROWSER=1: a failure there)."""
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        sync_playwright = None
    if sync_playwright is None or not Path(CHROMIUM).exists():
        if os.environ.get("TWEENKIT_REQUIRE_BROWSER") == "1":
            pytest.fail("browser tests need playwright and Debian's chromium (apt install chromium)")
        pytest.skip("no chromium here (apt install chromium) or no playwright")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, args=ARGS)
        yield b
        b.close()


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
