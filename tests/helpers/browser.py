"""Headless Chromium driven over the Chrome DevTools Protocol (CDP), for tests of pages.

Why this way: the system's ``chromium`` package is the browser (the test runner cannot
download one, which rules out playwright and pyppeteer, which fetch their own); CDP
over one websocket needs no driver binary matched to the browser version (selenium
needs ``chromium-driver`` of the same build) and gives what the tests ask: evaluate
JavaScript, read canvas pixels and watch every network request (the Network domain).
The websocket client is ``websocket-client`` (the ``test`` extra): small, pure Python,
synchronous, well kept.

The browser is started with ``--remote-debugging-port=0`` (it picks a free port) and a
fresh ``--user-data-dir``, where it writes the port to ``DevToolsActivePort``.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

import pytest

#: The browser binary looked for on PATH.
BROWSER = "chromium"


def browser_path() -> str | None:
    """The chromium binary, or None when it is not installed."""
    return shutil.which(BROWSER)


def need_browser() -> str:
    """The chromium binary; skip the test without it, but fail in CI (``CI=true``)."""
    path = browser_path()
    if path is None:
        reason = "needs headless Chromium: apt-get install chromium (.ci/run does it in CI)"
        if os.environ.get("CI", "").lower() in ("true", "1"):
            pytest.fail(f"CI: {reason}")
        pytest.skip(reason)
    return path


class Browser:
    """One headless Chromium with one page (tab), spoken to over CDP.

    Parameters
    ----------
    binary
        The chromium binary.
    width, height
        The window size in CSS pixels (device pixel ratio 1).
    """

    def __init__(self, binary: str, *, width: int = 1280, height: int = 900) -> None:
        import websocket  # websocket-client

        self._profile = tempfile.mkdtemp(prefix="wospp-chromium-")
        self._proc = subprocess.Popen(
            [
                binary,
                "--headless=new",
                "--remote-debugging-port=0",
                f"--user-data-dir={self._profile}",
                f"--window-size={width},{height}",
                "--force-device-scale-factor=1",
                "--no-first-run",
                "--no-default-browser-check",
                "--no-sandbox",  # CI runs as root, where the sandbox cannot start
                "--disable-extensions",
                "--disable-background-networking",
                "--disable-component-update",
                "--disable-sync",
                "about:blank",
            ],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        port, path = self._endpoint()
        self._ws = websocket.create_connection(
            f"ws://127.0.0.1:{port}{path}", timeout=30, suppress_origin=True
        )
        self._next = 0
        #: CDP events received (method, params), in order.
        self.events: list[tuple[str, dict[str, Any]]] = []
        target = self._call("Target.createTarget", url="about:blank")["targetId"]
        self._session = self._call("Target.attachToTarget", targetId=target, flatten=True)[
            "sessionId"
        ]
        for domain in ("Page", "Runtime", "Network"):
            self.call(f"{domain}.enable")

    def _endpoint(self) -> tuple[str, str]:
        active = Path(self._profile) / "DevToolsActivePort"
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:
            if active.is_file():
                lines = active.read_text().split()
                if len(lines) >= 2:
                    return lines[0], lines[1]
            if self._proc.poll() is not None:
                raise RuntimeError(f"chromium exited with status {self._proc.returncode}")
            time.sleep(0.05)
        raise RuntimeError("chromium did not open its debugging port within 30 s")

    def _call(self, method: str, session: str | None = None, **params: Any) -> dict[str, Any]:
        self._next += 1
        ident = self._next
        message: dict[str, Any] = {"id": ident, "method": method, "params": params}
        if session is not None:
            message["sessionId"] = session
        self._ws.send(json.dumps(message))
        while True:
            reply = json.loads(self._ws.recv())
            if reply.get("id") == ident:
                if "error" in reply:
                    raise RuntimeError(f"{method}: {reply['error']}")
                return reply.get("result", {})
            if "method" in reply:
                self.events.append((reply["method"], reply.get("params", {})))

    def call(self, method: str, **params: Any) -> dict[str, Any]:
        """Call a CDP method on the page; returns its result."""
        return self._call(method, self._session, **params)

    def wait_for(self, method: str, timeout: float = 30) -> dict[str, Any]:
        """Wait for the next CDP event ``method`` (one already received counts)."""
        deadline = time.monotonic() + timeout
        seen = len(self.events)
        for name, params in self.events[:seen]:
            if name == method:
                self.events.remove((name, params))
                return params
        while time.monotonic() < deadline:
            reply = json.loads(self._ws.recv())
            if "method" in reply:
                if reply["method"] == method:
                    return reply.get("params", {})
                self.events.append((reply["method"], reply.get("params", {})))
        raise TimeoutError(f"no {method} within {timeout} s")

    def open(self, url: str) -> None:
        """Load ``url`` afresh (via about:blank, so a new hash reloads) and wait for it."""
        for target in ("about:blank", url):
            # only a load event after this navigation counts
            self.events = [e for e in self.events if e[0] != "Page.loadEventFired"]
            self.call("Page.navigate", url=target)
            self.wait_for("Page.loadEventFired")

    def js(self, expression: str) -> Any:
        """The value of a JavaScript expression in the page (exceptions raise)."""
        out = self.call(
            "Runtime.evaluate", expression=expression, returnByValue=True, awaitPromise=True
        )
        if "exceptionDetails" in out:
            raise RuntimeError(f"{expression}: {out['exceptionDetails']}")
        return out["result"].get("value")

    def pixel(self, canvas: str, x: float, y: float) -> tuple[int, int, int]:
        """The RGB of the pixel at ``(x, y)`` (canvas pixels) of a canvas expression."""
        rgba = self.js(
            f"Array.from(({canvas}).getContext('2d').getImageData({int(x)}, {int(y)}, 1, 1).data)"
        )
        return int(rgba[0]), int(rgba[1]), int(rgba[2])

    def pixels(self, canvas: str, points: list[tuple[float, float]]) -> list[tuple[int, int, int]]:
        """The RGB of the pixels at ``points`` (canvas pixels), read in one call."""
        where = json.dumps([[int(x), int(y)] for x, y in points])
        rgb = self.js(
            f"(() => {{ const g = ({canvas}).getContext('2d');"
            f" return {where}.map(([x, y]) => Array.from(g.getImageData(x, y, 1, 1).data)"
            ".slice(0, 3)); })()"
        )
        return [(int(r), int(g), int(b)) for r, g, b in rgb]

    def requests(self) -> list[str]:
        """URLs of every request the page made so far (Network.requestWillBeSent)."""
        return [p["request"]["url"] for m, p in self.events if m == "Network.requestWillBeSent"]

    def screenshot(self, path: str | Path) -> None:
        """Write a PNG screenshot of the page."""
        import base64

        data = self.call("Page.captureScreenshot", format="png")["data"]
        Path(path).write_bytes(base64.b64decode(data))

    def close(self) -> None:
        """Close the connection and stop the browser."""
        try:
            self._ws.close()
        finally:
            self._proc.terminate()
            try:
                self._proc.wait(10)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
            shutil.rmtree(self._profile, ignore_errors=True)
