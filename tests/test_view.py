"""`clraster view` in a real browser: Debian's chromium driven by Playwright against the
command itself, started as a user starts it. Without chromium (apt-get install
chromium) or Playwright (in the dev extra) these tests skip and say which is missing."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import clraster as cr
from clraster.io import read_image

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
playwright = pytest.importorskip("playwright.sync_api", reason="Playwright is in the dev "
                                 "extra: pip install -e \".[dev]\"")
pytestmark = pytest.mark.skipif(CHROMIUM is None, reason="the browser tests need Debian's "
                                "chromium: apt-get install chromium")

ROOT = Path(__file__).resolve().parents[1]
CAMERA = "[camera]\neye = [2.2, 0.9, 2.4]\ntarget = [0.0, 0.05, 0.15]\nfov_y = 38.0\n"
HOME_EYE = CAMERA.splitlines()[1]  # the page's camera until it orbits, and after a reset
REST = f"""
[[lights]]
type = "directional"
direction = [-0.6, -0.8, -0.5]

[[meshes]]
file = "{ROOT / 'data/spot/spot_triangulated.obj'}"
transform = {{ rotate = [0.0, 1.0, 0.0, 150.0] }}

[meshes.material]
texture = {{ file = "{ROOT / 'data/spot/spot_texture.png'}" }}
"""
SIZE = "320x240"


class Server:
    """`clraster view SCENE --no-browser --port 0`, its URL from its first line."""

    def __init__(self, scene: Path) -> None:
        self.process = subprocess.Popen(
            [sys.executable, "-m", "clraster", "view", str(scene), "--no-browser", "--port",
             "0", "--resolution", SIZE], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
            text=True, cwd=ROOT,
            # a shell starts background jobs with SIGINT ignored: restore the default
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        line = self.process.stdout.readline()
        assert " at http://127.0.0.1:" in line, line + self.process.stderr.read()
        self.url = line.split(" at ")[1].split()[0]

    def stop(self) -> tuple[int, str]:
        self.process.send_signal(signal.SIGINT)
        _, err = self.process.communicate(timeout=60)
        return self.process.returncode, err


@pytest.fixture()
def scene_file(tmp_path) -> Path:
    path = tmp_path / "spot.toml"
    path.write_text(CAMERA + REST)
    return path


@pytest.fixture()
def server(scene_file):
    server = Server(scene_file)
    yield server
    if server.process.poll() is None:
        server.stop()


@pytest.fixture(scope="module")
def browser():
    with playwright.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        yield browser
        browser.close()


def open_page(browser, url: str, errors: list[str]):
    page = browser.new_page(viewport={"width": 1000, "height": 700}, accept_downloads=True)
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.goto(url)
    return page


def frames_shown(page) -> int:
    return int(page.get_attribute("#picture-a", "data-frames") or 0)


def wait_for_frames(page, count: int) -> None:
    page.wait_for_function(
        f"Number(document.getElementById('picture-a').dataset.frames || 0) >= {count}",
        timeout=60000)


def settled(page) -> None:
    """Until a full-size frame (not a preview) is shown and no other comes for 0.5 s."""
    page.wait_for_function("document.getElementById('picture-a').dataset.preview === 'false'",
                           timeout=60000)
    while True:
        before = frames_shown(page)
        time.sleep(0.5)
        if frames_shown(page) == before:
            return


def test_the_page_renders_orbits_switches_and_compares(browser, server, tmp_path):
    errors: list[str] = []
    page = open_page(browser, server.url, errors)
    wait_for_frames(page, 1)
    settled(page)
    assert page.inner_text("#camera-toml").startswith(f"[camera]\n{HOME_EYE}")
    first_src = page.get_attribute("#picture-a", "src")

    # a drag orbits: the camera and the picture change
    box = page.locator("#stage").bounding_box()
    x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    page.mouse.move(x, y)
    page.mouse.down()
    for step in range(1, 8):
        page.mouse.move(x + 15 * step, y + 3 * step)
    page.mouse.up()
    # the orbit's frames may take longer than settled's half second on a loaded machine
    page.wait_for_function("!document.getElementById('camera-toml').textContent"
                           f".includes({HOME_EYE!r})", timeout=60000)
    settled(page)
    assert page.get_attribute("#picture-a", "src") != first_src

    # Gouraud and back to Phong: the variant key shown follows
    page.select_option("#shading", '"gouraud"')
    page.wait_for_function("document.getElementById('variant-key').textContent"
                           ".includes('-DSHADING=1')", timeout=60000)
    page.select_option("#shading", '"phong"')
    page.wait_for_function("document.getElementById('variant-key').textContent"
                           ".includes('-DSHADING=2')", timeout=60000)

    # split view: both pictures, B's own variant, a divider that moves
    page.select_option("#compare", "split")
    page.select_option("#filter-b", '"nearest"')
    page.wait_for_function("!document.getElementById('picture-b').hidden && "
                           "document.getElementById('variant-key-b').textContent"
                           ".includes('TEX_FILTER=0')", timeout=60000)
    assert page.is_visible("#picture-b") and page.is_visible("#divider")
    before = page.evaluate("getComputedStyle(document.getElementById('picture-b')).clipPath")
    divider = page.locator("#divider").bounding_box()
    page.mouse.move(divider["x"] + 2, divider["y"] + 20)
    page.mouse.down()
    page.mouse.move(divider["x"] - 40, divider["y"] + 20)
    page.mouse.up()
    assert page.evaluate("getComputedStyle(document.getElementById('picture-b')).clipPath") \
        != before
    settled(page)
    # the README's picture of the page (CLRASTER_DOCS_SCREENSHOT=1 writes it there)
    shot = ROOT / "docs/images/viewer.png" if os.environ.get("CLRASTER_DOCS_SCREENSHOT") \
        else tmp_path / "viewer.png"
    page.screenshot(path=str(shot))
    page.select_option("#compare", "difference")
    page.wait_for_function("document.getElementById('picture-b').hidden", timeout=60000)
    # another channel, a projection for spot's texture, and the reset (the key r)
    page.select_option("#compare", "off")
    shown = frames_shown(page)
    page.select_option("#channel", '"depth"')
    page.select_option("#mapping", '"spherical"')
    wait_for_frames(page, shown + 2)
    page.locator("#stage").focus()
    page.keyboard.press("r")
    # waited for, not asserted after settled: a CI run's reset frame came after its half
    # second (the camera shown is the last frame's)
    page.wait_for_function("document.getElementById('camera-toml').textContent"
                           f".includes({HOME_EYE!r})", timeout=60000)
    assert errors == []


def test_saving_gives_the_png_clraster_render_gives(browser, server, scene_file, tmp_path):
    errors: list[str] = []
    page = open_page(browser, server.url, errors)
    wait_for_frames(page, 1)
    page.keyboard.press("ArrowLeft")  # orbit a step: a camera the scene file does not hold
    settled(page)
    with page.expect_download() as download:
        page.click("#save-png")
    saved = tmp_path / "saved.png"
    download.value.save_as(saved)
    # the same camera through a scene file and the command line
    viewed = tmp_path / "viewed.toml"
    viewed.write_text(page.inner_text("#camera-toml") + REST)
    rendered = tmp_path / "rendered.png"
    subprocess.run([sys.executable, "-m", "clraster", "render", str(viewed), "--resolution",
                    SIZE, "-o", str(rendered)], check=True, cwd=ROOT)
    assert np.array_equal(read_image(saved)[0], read_image(rendered)[0])
    with page.expect_download() as download:
        page.click("#save-exr")
    exr = tmp_path / "saved.exr"
    download.value.save_as(exr)
    pixels, names = read_image(exr)
    assert names[:4] == ("R", "G", "B", "A") and pixels.shape[:2] == (240, 320)
    assert errors == []


def test_a_broken_scene_shows_its_error_and_the_server_goes_on(browser, tmp_path):
    broken = tmp_path / "broken.toml"
    broken.write_text(CAMERA + REST.replace("texture = {", "texture = { wrapp = 1, "))
    server = Server(broken)
    try:
        errors: list[str] = []
        page = open_page(browser, server.url, errors)
        page.wait_for_selector("#error:not([hidden])", timeout=60000)
        assert "unknown key 'wrapp'" in page.inner_text("#error")
        broken.write_text(CAMERA + REST)  # fixed: the page recovers by itself
        wait_for_frames(page, 1)
        assert not page.is_visible("#error")
        # two tabs at once, then one closed and the other reloaded
        other = open_page(browser, server.url, errors)
        wait_for_frames(other, 1)
        other.close()
        page.reload()
        wait_for_frames(page, 1)
        assert errors == []
        assert server.process.poll() is None
    finally:
        code, err = server.stop()
    assert code == 130
    assert err.strip().splitlines()[-1] == "clraster: interrupted; nothing was written"


def test_view_refuses_a_missing_scene_and_a_taken_port(tmp_path, scene_file):
    done = subprocess.run([sys.executable, "-m", "clraster", "view", str(tmp_path / "no.toml"),
                           "--no-browser"], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 2 and "scene file not found" in done.stderr
    server = Server(scene_file)
    try:
        port = server.url.rsplit(":", 1)[1].strip("/")
        done = subprocess.run([sys.executable, "-m", "clraster", "view", str(scene_file),
                               "--no-browser", "--port", port], capture_output=True,
                              text=True, cwd=ROOT, timeout=120)
        assert done.returncode == 2 and "cannot listen on 127.0.0.1:" in done.stderr
    finally:
        server.stop()


def test_a_frame_and_a_batch_show_as_pictures_in_jupyter(ctx):
    scene = cr.load_scene(ROOT / "configs/scenes/spot.toml")
    frame = cr.render(ctx, scene, resolution=(30, 40))
    png = frame._repr_png_()
    assert png.startswith(b"\x89PNG")
    batch = cr.render_batch(ctx, scene, scene.camera.orbit(4), resolution=(30, 40))
    from io import BytesIO

    from PIL import Image
    assert Image.open(BytesIO(batch._repr_png_())).size == (80, 60)  # a 2 x 2 grid
    assert Image.open(BytesIO(png)).size == (40, 30)
