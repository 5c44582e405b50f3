"""Open a page from disk in headless Chromium and report what went wrong loading it.

Speaks the DevTools protocol over ``--remote-debugging-pipe`` (JSON messages ending in
NUL on file descriptors 3 and 4), so no websocket package is needed: failed requests
(Network.loadingFailed, and HTTP-level errors such as a missing file://), console errors,
uncaught exceptions and error log entries are collected until the load event, then a
screenshot is taken.
"""

from __future__ import annotations

import base64
import json
import os
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--remote-debugging-pipe",
]


@dataclass
class PageLoad:
    problems: list[str] = field(default_factory=list)
    requests: list[str] = field(default_factory=list)  # every URL requested
    screenshot: bytes = b""


def chromium() -> str:
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if path := shutil.which(name):
            return path
    raise AssertionError(
        "no Chromium on this machine: `apt-get install -y chromium` (bash .ci/run does it)"
    )


class _Pipe:
    def __init__(self, write_fd: int, read_fd: int):
        self.write_fd, self.read_fd, self.buffer, self.next_id = write_fd, read_fd, b"", 0
        self.events: list[dict] = []

    def send(self, method: str, params: dict | None = None, session: str | None = None) -> int:
        self.next_id += 1
        message = {"id": self.next_id, "method": method, "params": params or {}}
        if session:
            message["sessionId"] = session
        os.write(self.write_fd, json.dumps(message).encode() + b"\0")
        return self.next_id

    def read(self, deadline: float) -> dict:
        while b"\0" not in self.buffer:
            if time.monotonic() > deadline:
                raise TimeoutError("Chromium did not answer in time")
            chunk = os.read(self.read_fd, 1 << 20)
            if not chunk:
                raise EOFError("Chromium closed the pipe")
            self.buffer += chunk
        message, self.buffer = self.buffer.split(b"\0", 1)
        return json.loads(message)

    def call(self, method, params=None, session=None, deadline=None) -> dict:
        wanted = self.send(method, params, session)
        while True:
            message = self.read(deadline)
            if message.get("id") == wanted:
                if "error" in message:
                    raise RuntimeError(f"{method}: {message['error']}")
                return message.get("result", {})
            self.events.append(message)


def load(page: Path, width: int = 1300, height: int = 2000, timeout: float = 30.0) -> PageLoad:
    """Load ``page`` (a file), wait for its load event, and screenshot the viewport."""
    deadline = time.monotonic() + timeout
    to_chrome_r, to_chrome_w = os.pipe()
    from_chrome_r, from_chrome_w = os.pipe()
    profile = tempfile.mkdtemp(prefix="chromium-profile-")
    command = [chromium(), *FLAGS, f"--user-data-dir={profile}", f"--window-size={width},{height}"]

    def wire_fds():
        os.dup2(to_chrome_r, 3)
        os.dup2(from_chrome_w, 4)

    proc = subprocess.Popen(
        command,
        preexec_fn=wire_fds,
        pass_fds=(3, 4),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    os.close(to_chrome_r)
    os.close(from_chrome_w)
    pipe, result = _Pipe(to_chrome_w, from_chrome_r), PageLoad()
    try:
        target = pipe.call("Target.createTarget", {"url": "about:blank"}, deadline=deadline)
        session = pipe.call(
            "Target.attachToTarget",
            {"targetId": target["targetId"], "flatten": True},
            deadline=deadline,
        )["sessionId"]
        for domain in ("Page", "Runtime", "Log", "Network"):
            pipe.call(f"{domain}.enable", session=session, deadline=deadline)
        pipe.call("Page.navigate", {"url": page.resolve().as_uri()}, session, deadline)
        while not any(e.get("method") == "Page.loadEventFired" for e in pipe.events):
            pipe.events.append(pipe.read(deadline))
        shot = pipe.call("Page.captureScreenshot", {"format": "png"}, session, deadline)
        result.screenshot = base64.b64decode(shot["data"])
        for event in pipe.events:
            _note(event, result)
        pipe.send("Browser.close")
    finally:
        os.close(to_chrome_w)
        os.close(from_chrome_r)
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        shutil.rmtree(profile, ignore_errors=True)
    return result


def _note(event: dict, result: PageLoad) -> None:
    method, params = event.get("method"), event.get("params", {})
    if method == "Network.requestWillBeSent":
        result.requests.append(params["request"]["url"])
    elif method == "Network.loadingFailed":
        result.problems.append(f"failed load: {params.get('errorText')} ({params.get('type')})")
    elif method == "Network.responseReceived" and params["response"].get("status", 200) >= 400:
        result.problems.append(f"HTTP {params['response']['status']}: {params['response']['url']}")
    elif method == "Runtime.exceptionThrown":
        result.problems.append(f"exception: {params['exceptionDetails'].get('text')}")
    elif method == "Runtime.consoleAPICalled" and params.get("type") in ("error", "assert"):
        args = " ".join(str(a.get("value", a.get("description"))) for a in params.get("args", []))
        result.problems.append(f"console.{params['type']}: {args}")
    elif method == "Log.entryAdded" and params["entry"].get("level") == "error":
        result.problems.append(f"log: {params['entry'].get('text')} {params['entry'].get('url')}")
