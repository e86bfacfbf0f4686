"""Headless Chromium driven through its DevTools protocol over a pipe (--remote-debugging-pipe:
JSON messages ending in NUL on file descriptors 3 and 4), so the tests need no WebDriver and no
websocket package: Debian's `chromium` package is enough.

    python3 test/browser.py REPORT.html SCREENSHOT.png   # a screenshot of a report's map, first asset shown
"""
import base64
import json
import os
import select
import shutil
import subprocess
import sys
import tempfile
import time

#: Flags for a closed network and a throw-away profile (nothing phones home, nothing is kept).
FLAGS = ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
         "--disable-component-update", "--disable-sync", "--no-first-run", "--disable-default-apps",
         "--disable-extensions", "--mute-audio", "--hide-scrollbars")
#: Run in every page before its own scripts: records alerts and Content-Security-Policy violations.
WATCH = ("window.__alerts = []; window.alert = window.confirm = window.prompt = function (m) {"
         " window.__alerts.push(String(m)); };"
         " window.__csp = []; document.addEventListener('securitypolicyviolation', function (e) {"
         " window.__csp.push(e.violatedDirective + ' ' + e.blockedURI); });")


def find_chromium():
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    return None


class BrowserError(RuntimeError):
    pass


class Chromium:
    """One headless Chromium and one page; a context manager."""

    def __init__(self, width=1280, height=1000, timeout=60.0):
        exe = find_chromium()
        if exe is None:
            raise BrowserError("chromium is not installed (Debian: apt-get install chromium; `make system` does it)")
        self.timeout = timeout
        self.profile = tempfile.mkdtemp(prefix="geotagger-chromium-")
        to_child_r, self._to_child = os.pipe()
        self._from_child, from_child_w = os.pipe()

        def arrange_fds():  # the child's fd 3 reads our commands, fd 4 writes its answers
            a, b = os.dup(to_child_r), os.dup(from_child_w)
            os.dup2(a, 3)
            os.dup2(b, 4)

        self.proc = subprocess.Popen(
            [exe, *FLAGS, f"--user-data-dir={self.profile}", "--remote-debugging-pipe",
             f"--window-size={width},{height}", "about:blank"],
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            preexec_fn=arrange_fds, close_fds=False)  # Python's own descriptors are close-on-exec
        os.close(to_child_r)
        os.close(from_child_w)
        self._buffer = b""
        self._next_id = 0
        self.events = []
        self.session = None
        target = self.send("Target.createTarget", {"url": "about:blank"}, session=False)["targetId"]
        self.session = self.send("Target.attachToTarget", {"targetId": target, "flatten": True},
                                 session=False)["sessionId"]
        for domain in ("Page", "Runtime", "Network", "Log"):
            self.send(f"{domain}.enable")
        self.send("Emulation.setDeviceMetricsOverride",
                  {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False})
        self.send("Page.addScriptToEvaluateOnNewDocument", {"source": WATCH})

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        if self.proc.poll() is None:
            try:
                self.send("Browser.close", session=False, wait=False)
                self.proc.wait(10)
            except (BrowserError, OSError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait()
        for fd in (self._to_child, self._from_child):
            try:
                os.close(fd)
            except OSError:
                pass
        shutil.rmtree(self.profile, ignore_errors=True)

    # -- the protocol --

    def _read_message(self, deadline):
        while b"\0" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise BrowserError("chromium did not answer in time")
            ready, _, _ = select.select([self._from_child], [], [], left)
            if ready:
                chunk = os.read(self._from_child, 1 << 20)
                if not chunk:
                    ended = self.proc.poll() is not None
                    err = self.proc.stderr.read().decode(errors="replace")[-2000:] if ended else ""
                    raise BrowserError(f"chromium closed the pipe {err}")
                self._buffer += chunk
        raw, self._buffer = self._buffer.split(b"\0", 1)
        return json.loads(raw)

    def send(self, method, params=None, session=True, wait=True):
        self._next_id += 1
        message = {"id": self._next_id, "method": method, "params": params or {}}
        if session and self.session:
            message["sessionId"] = self.session
        os.write(self._to_child, json.dumps(message).encode() + b"\0")
        if not wait:
            return None
        deadline = time.monotonic() + self.timeout
        while True:
            msg = self._read_message(deadline)
            if msg.get("id") == self._next_id:
                if "error" in msg:
                    raise BrowserError(f"{method}: {msg['error']}")
                return msg.get("result", {})
            if "method" in msg:
                self.events.append(msg)

    def wait_event(self, method, timeout=None):
        deadline = time.monotonic() + (timeout or self.timeout)
        for k, msg in enumerate(self.events):
            if msg.get("method") == method:
                return self.events.pop(k)
        while True:
            msg = self._read_message(deadline)
            if msg.get("method") == method:
                return msg
            if "method" in msg:
                self.events.append(msg)

    # -- what the tests do --

    def open(self, path):
        self.send("Page.navigate", {"url": f"file://{os.path.abspath(path)}"})
        self.wait_event("Page.loadEventFired")

    def evaluate(self, expression):
        result = self.send("Runtime.evaluate", {"expression": expression, "returnByValue": True,
                                                "awaitPromise": True})
        if "exceptionDetails" in result:
            raise BrowserError(f"{expression}: {result['exceptionDetails']}")
        return result["result"].get("value")

    def click_element(self, selector):
        """A real mouse click (pressed, released) at the centre of the first element matching selector."""
        box = self.evaluate(f"(function () {{ var e = document.querySelector({json.dumps(selector)});"
                            " if (!e) return null; var r = e.getBoundingClientRect();"
                            # scroll the page only (scrollIntoView would also scroll Leaflet's map pane)
                            " if (r.top < 0 || r.bottom > window.innerHeight) {"
                            " window.scrollBy(0, r.top - window.innerHeight / 2); r = e.getBoundingClientRect(); }"
                            " return [r.left + r.width / 2, r.top + r.height / 2]; })()")
        if box is None:
            raise BrowserError(f"nothing matches {selector}")
        x, y = box
        self.send("Input.dispatchMouseEvent", {"type": "mouseMoved", "x": x, "y": y})
        for kind in ("mousePressed", "mouseReleased"):
            self.send("Input.dispatchMouseEvent", {"type": kind, "x": x, "y": y, "button": "left", "clickCount": 1})

    def screenshot(self, path, selector=None):
        params = {"format": "png"}
        if selector:
            r = self.evaluate(f"(function () {{ var r = document.querySelector({json.dumps(selector)})"
                              ".getBoundingClientRect(); return [r.left + window.scrollX, r.top + window.scrollY,"
                              " r.width, r.height]; })()")
            params["clip"] = {"x": r[0], "y": r[1], "width": r[2], "height": r[3], "scale": 1}
        with open(path, "wb") as f:
            f.write(base64.b64decode(self.send("Page.captureScreenshot", params)["data"]))

    def requested_urls(self):
        return [e["params"]["request"]["url"] for e in self.events if e.get("method") == "Network.requestWillBeSent"]

    def log_entries(self):
        return [e["params"]["entry"] for e in self.events if e.get("method") == "Log.entryAdded"]


def main(argv):
    if len(argv) != 3:
        sys.exit(__doc__.strip().splitlines()[-1].strip())
    with Chromium(width=1280, height=760) as browser:
        browser.open(argv[1])
        # close in on the first asset of the table, then click it as a user would
        browser.evaluate("(function () { var d = JSON.parse(document.getElementById('report-data').textContent);"
                         " window.geotaggerReport.map.setView(d.assets[0].ll, 20, {animate: false}); })()")
        time.sleep(0.5)
        first = browser.evaluate("JSON.parse(document.getElementById('report-data').textContent).assets[0].id")
        browser.click_element(f"path.asset-{first}")
        time.sleep(0.3)
        browser.screenshot(argv[2], "#layout")
    print(argv[2])


if __name__ == "__main__":
    main(sys.argv)
