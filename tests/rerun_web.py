"""A `.rrd` file in Rerun's own web viewer, rendered by Debian's Chromium, headless.

The native viewer needs a GPU or a display (under Xvfb, Mesa's llvmpipe lacks the R32Float
render target wgpu asks for, and lavapipe's Vulkan drew a black screen); the web viewer is the
same viewer compiled to wasm, and Chromium draws its WebGL with SwiftShader on the CPU. The
rerun CLI serves the file (gRPC) and the viewer (HTTP) on 127.0.0.1; the page's only other
requests (a web font, the examples list) are refused, and are returned so a test can see nothing else was asked for.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from browser_helpers import CHROMIUM, SCREENSHOTS, open_page, sync_playwright

ARGS = ["--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
        "--ignore-gpu-blocklist", "--disable-background-networking", "--disable-component-update", "--disable-sync"]
LOCAL = "http://127.0.0.1:"
SHOT_MS = 120_000
# what the viewer page asks of the internet, refused here: its web font and its examples list
REFUSED = {"fonts.googleapis.com", "app.rerun.io"}


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_port(port: int, server: subprocess.Popen, seconds: float = 30) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        if server.poll() is not None:
            raise AssertionError(f"rerun --serve-web exited with status {server.returncode}")
        with socket.socket() as s:
            if s.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.2)
    raise AssertionError(f"rerun --serve-web did not listen on 127.0.0.1:{port} in {seconds} s")


def _pixels(png: bytes) -> np.ndarray:
    import cv2

    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def render_rrd(*files: Path, viewport=(1400, 900), keep_as: str | None = None, seconds: float = 300) -> dict:
    """Serve `files` (an .rrd, optionally a .rbl blueprint) and screenshot the web viewer once it
    has settled: polled every 2 s until three shots in a row are identical and differ from the
    first (the viewer's loading screen). SwiftShader draws every frame on the CPU, so on a loaded
    machine one screenshot can take well over Playwright's default 30 s; each gets SHOT_MS.
    Returns the final PNG, the first one, the console lines and every URL the page requested."""
    if not CHROMIUM.exists():
        pytest.skip(f"{CHROMIUM} is missing: `apt-get install -y chromium` (make test does)")
    web, grpc = _free_port(), _free_port()
    server = subprocess.Popen([sys.executable, "-m", "rerun", "--serve-web", *map(str, files), "--bind", "127.0.0.1",
                               "--web-viewer-port", str(web), "--port", str(grpc)],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    seen: dict = {"console": [], "requests": []}
    try:
        _wait_for_port(web, server)
        _wait_for_port(grpc, server)
        url = f"{LOCAL}{web}/?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A{grpc}%2Fproxy&renderer=webgl"
        with sync_playwright() as p:
            browser, page = open_page(p, ARGS, viewport, seen)
            page.route("**/*", lambda r: r.continue_() if r.request.url.startswith(LOCAL) else r.abort())
            page.goto(url)
            shots = [page.screenshot(timeout=SHOT_MS)]
            deadline = time.monotonic() + seconds
            while time.monotonic() < deadline:
                time.sleep(2)
                shots.append(page.screenshot(timeout=SHOT_MS))
                last = shots[-3:]
                if len(shots) > 3 and last[0] == last[1] == last[2] != shots[0]:
                    break
            else:
                raise AssertionError(f"the web viewer did not settle in {seconds} s")
            browser.close()
    finally:
        os.killpg(server.pid, signal.SIGTERM)  # `python -m rerun` runs the viewer's binary as a child
        server.wait(timeout=10)
    seen["first"], seen["shot"] = shots[0], shots[-1]
    seen["pixels"] = _pixels(shots[-1])
    if SCREENSHOTS and keep_as:
        Path(SCREENSHOTS, keep_as).write_bytes(shots[-1])
    return seen
