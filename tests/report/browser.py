"""Headless Chromium over its DevTools protocol on a pipe (``--remote-debugging-pipe``): no
WebSocket, no extra package. Chromium reads NUL-terminated JSON commands on its fd 3 and writes
replies and events on its fd 4.

``page_problems(chromium, index, width_px, screenshot)`` loads a report at a viewport width and
returns what a reader would notice: images that did not load, elements wider than the viewport
outside a scrolling box, contents links that resolve to no element.
"""

from __future__ import annotations

import base64
import fcntl
import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

LOAD_TIMEOUT_S = 60.0
VIEWPORT_HEIGHT_PX = 900

CHECK_JS = r"""
(() => {
  const vw = document.documentElement.clientWidth;
  const scrolls = el => { for (let p = el.parentElement; p; p = p.parentElement) {
      const o = getComputedStyle(p).overflowX; if (o === 'auto' || o === 'scroll') return true; } return false; };
  const images = [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.alt.slice(0, 80));
  const wide = [...document.body.querySelectorAll('*')].filter(el => {
      const r = el.getBoundingClientRect(); return (r.right > vw + 1 || r.left < -1) && !scrolls(el); })
    .map(el => `${el.tagName.toLowerCase()} ${Math.round(el.getBoundingClientRect().width)} px: ${(el.textContent || el.alt || '').slice(0, 50)}`);
  const links = [...document.querySelectorAll('nav a[href^="#"]')].map(a => decodeURIComponent(a.getAttribute('href').slice(1)));
  return JSON.stringify({viewport: vw, page_width: document.documentElement.scrollWidth, images: document.images.length,
                         unloaded: images, wide: wide.slice(0, 20), links: links.length,
                         broken_links: links.filter(id => !document.getElementById(id))});
})()
"""


def chromium_path() -> str | None:
    return shutil.which("chromium") or shutil.which("chromium-browser")


class Chromium:
    """One headless Chromium and one page of it, driven by DevTools commands."""

    def __init__(self, executable: str) -> None:
        to_browser_r, self._to_browser = os.pipe()
        self._from_browser, from_browser_w = os.pipe()
        self._profile = tempfile.TemporaryDirectory(prefix="rtahs-chromium-")
        # the child's fds 3 and 4 must be the pipe's ends; dup them high first so that dup2 never clobbers one
        high_r, high_w = fcntl.fcntl(to_browser_r, fcntl.F_DUPFD, 100), fcntl.fcntl(from_browser_w, fcntl.F_DUPFD, 100)

        def pipes_as_3_and_4() -> None:
            os.dup2(high_r, 3)
            os.dup2(high_w, 4)

        self.process = subprocess.Popen(
            [executable, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars", "--remote-debugging-pipe",
             f"--user-data-dir={self._profile.name}", "--no-first-run", "--allow-file-access-from-files", "about:blank"],
            pass_fds=(3, 4), preexec_fn=pipes_as_3_and_4, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        for fd in (to_browser_r, from_browser_w, high_r, high_w):
            os.close(fd)
        self._buffer = b""
        self._next_id = 0
        targets = self.send("Target.getTargets")["targetInfos"]
        page = next(t["targetId"] for t in targets if t["type"] == "page")
        self.session = self.send("Target.attachToTarget", targetId=page, flatten=True)["sessionId"]

    def send(self, method: str, session: bool = False, **params: Any) -> dict:
        """Send one command (to the page's session if ``session``) and return its result."""
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params} | ({"sessionId": self.session} if session else {})
        os.write(self._to_browser, json.dumps(message).encode() + b"\0")
        while True:
            reply = self._read()
            if reply.get("id") == self._next_id:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})

    def _read(self) -> dict:
        while b"\0" not in self._buffer:
            chunk = os.read(self._from_browser, 1 << 20)
            if not chunk:
                raise RuntimeError("chromium closed its DevTools pipe")
            self._buffer += chunk
        message, _, self._buffer = self._buffer.partition(b"\0")
        return json.loads(message)

    def evaluate(self, expression: str) -> Any:
        return self.send("Runtime.evaluate", session=True, expression=expression, returnByValue=True)["result"].get("value")

    def open(self, url: str, width_px: int) -> None:
        """Load ``url`` at a viewport ``width_px`` wide (a phone's below 600 px) and wait until it and its images have loaded."""
        self.send("Emulation.setDeviceMetricsOverride", session=True, width=width_px, height=VIEWPORT_HEIGHT_PX, deviceScaleFactor=1,
                  mobile=width_px < 600)
        self.send("Page.navigate", session=True, url=url)
        deadline = time.monotonic() + LOAD_TIMEOUT_S
        while not self.evaluate("document.readyState === 'complete' && [...document.images].every(i => i.complete)"):
            if time.monotonic() > deadline:
                raise TimeoutError(f"{url} did not load in {LOAD_TIMEOUT_S:g} s")
            time.sleep(0.1)

    def screenshot(self, path: Path) -> Path:
        """The first screen, as a reader sees it on opening the page."""
        path.write_bytes(base64.b64decode(self.send("Page.captureScreenshot", session=True, format="png")["data"]))
        return path

    def close(self) -> None:
        try:
            self.send("Browser.close")
        except RuntimeError:
            pass
        try:
            self.process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.process.kill()
            self.process.wait()
        os.close(self._to_browser)
        os.close(self._from_browser)
        self._profile.cleanup()


def page_problems(chromium: Chromium, index: Path, width_px: int, screenshot: Path) -> dict:
    """Load ``index`` at ``width_px``, save the first screen to ``screenshot`` and return the checks' findings."""
    chromium.open(index.resolve().as_uri(), width_px)
    chromium.screenshot(screenshot)
    return json.loads(chromium.evaluate(CHECK_JS))
