#!/usr/bin/env python3
"""The live page in a real browser: Debian's headless chromium, driven over the Chrome
DevTools Protocol by a small WebSocket client written with the standard library only.

    live_browser_test.py WINGMAN_BINARY SOURCE_DIR OUT_DIR

Starts `wingman live` on the 2D no-fly scenario, loads the page, checks that it draws the
five aircraft and the potential field and that the clock advances, presses the right arrow
(a heading change of +10 degrees) and checks that the leader's commanded heading follows,
drops an obstacle with a click on the map and sees it in the frames, then saves a
screenshot (OUT_DIR/live-page.png). Every wait is bounded. Exit 0 pass, 1 fail,
77 skipped (no chromium, unless WINGMAN_REQUIRE_CHROMIUM=1: CI requires it).
"""

import base64
import ctypes
import json
import os
import re
import shutil
import signal
import socket
import struct
import subprocess
import sys
import tempfile
import time
import urllib.request

DEADLINE = time.monotonic() + 90  # the whole test


def die_with_parent():
    """In a child: SIGKILL when this test process dies, even if it is killed (a timeout)."""
    ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG


def fail(msg):
    print("FAIL:", msg, flush=True)
    sys.exit(1)


def wait_for(what, cond, timeout):
    end = min(time.monotonic() + timeout, DEADLINE)
    while time.monotonic() < end:
        v = cond()
        if v:
            return v
        time.sleep(0.1)
    fail("timed out waiting for " + what)


class DevTools:
    """One CDP session over a WebSocket (RFC 6455 client: masked text frames out)."""

    def __init__(self, ws_url):
        m = re.match(r"ws://([^:/]+):(\d+)(/.*)", ws_url)
        self.sock = socket.create_connection((m.group(1), int(m.group(2))), timeout=30)
        key = base64.b64encode(os.urandom(16)).decode()
        self.sock.sendall(
            (f"GET {m.group(3)} HTTP/1.1\r\nHost: {m.group(1)}:{m.group(2)}\r\n"
             "Upgrade: websocket\r\nConnection: Upgrade\r\n"
             f"Sec-WebSocket-Key: {key}\r\nSec-WebSocket-Version: 13\r\n\r\n").encode())
        head = b""
        while b"\r\n\r\n" not in head:
            chunk = self.sock.recv(4096)
            if not chunk:
                fail("devtools closed the handshake")
            head += chunk
        if b" 101 " not in head.split(b"\r\n")[0]:
            fail("devtools handshake: " + head.decode(errors="replace"))
        self.buf = head.split(b"\r\n\r\n", 1)[1]
        self.next_id = 0

    def _read(self, n):
        while len(self.buf) < n:
            chunk = self.sock.recv(1 << 20)
            if not chunk:
                fail("devtools connection closed")
            self.buf += chunk
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def _frame(self):
        b0, b1 = self._read(2)
        n = b1 & 0x7F
        if n == 126:
            n = struct.unpack(">H", self._read(2))[0]
        elif n == 127:
            n = struct.unpack(">Q", self._read(8))[0]
        mask = self._read(4) if b1 & 0x80 else None
        data = self._read(n)
        if mask:
            data = bytes(c ^ mask[i % 4] for i, c in enumerate(data))
        return b0 & 0x80, b0 & 0x0F, data

    def _message(self):
        parts = []
        while True:
            fin, op, data = self._frame()
            if op == 0x9:  # ping
                continue
            parts.append(data)
            if fin:
                return b"".join(parts).decode()

    def call(self, method, **params):
        self.next_id += 1
        payload = json.dumps({"id": self.next_id, "method": method, "params": params}).encode()
        header = bytes([0x81])
        n = len(payload)
        if n < 126:
            header += bytes([0x80 | n])
        elif n < 65536:
            header += bytes([0x80 | 126]) + struct.pack(">H", n)
        else:
            header += bytes([0x80 | 127]) + struct.pack(">Q", n)
        mask = os.urandom(4)
        self.sock.sendall(header + mask + bytes(c ^ mask[i % 4] for i, c in enumerate(payload)))
        while True:  # events arrive in between; the answer carries our id
            msg = json.loads(self._message())
            if msg.get("id") == self.next_id:
                if "error" in msg:
                    fail(f"{method}: {msg['error']}")
                return msg.get("result", {})

    def eval(self, expr):
        r = self.call("Runtime.evaluate", expression=expr, returnByValue=True)
        if "exceptionDetails" in r:
            fail(f"page error in {expr}: {r['exceptionDetails']}")
        return r["result"].get("value")

    def key(self, key, code, vk):
        for kind in ("keyDown", "keyUp"):
            self.call("Input.dispatchKeyEvent", type=kind, key=key, code=code,
                      windowsVirtualKeyCode=vk, nativeVirtualKeyCode=vk)


def main():
    binary, source, out_dir = sys.argv[1:4]
    chromium = shutil.which("chromium")
    if not chromium:
        if os.environ.get("WINGMAN_REQUIRE_CHROMIUM") == "1":
            fail("chromium is not installed (scripts/install-deps.sh installs it)")
        print("SKIP: no chromium")
        sys.exit(77)
    os.makedirs(out_dir, exist_ok=True)
    procs = []
    profile = tempfile.mkdtemp(prefix="wingman-chromium-")
    try:
        err = open(os.path.join(out_dir, "live-browser-wingman.err"), "w+")
        live = subprocess.Popen(
            [binary, "live", os.path.join(source, "configs/paper/apf-2d-nofly.yaml"), "--port",
             "0", "--time-scale", "4"], stdout=subprocess.DEVNULL, stderr=err,
            preexec_fn=die_with_parent)
        procs.append(live)

        def address():
            err.seek(0)
            m = re.search(r"open (http://127\.0\.0\.1:\d+/)", err.read())
            return m and m.group(1)
        url = wait_for("wingman live's address", address, 20)

        browser = subprocess.Popen(
            [chromium, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
             "--no-first-run", "--disable-background-networking", "--disable-component-update",
             "--disable-sync", f"--user-data-dir={profile}", "--remote-debugging-port=0",
             "--window-size=1400,900", "--hide-scrollbars", "--mute-audio", "about:blank"],
            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, preexec_fn=die_with_parent)
        procs.append(browser)
        port_file = os.path.join(profile, "DevToolsActivePort")
        wait_for("chromium's DevTools port", lambda: os.path.exists(port_file) and
                 len(open(port_file).read().split()) >= 2, 30)
        devtools_port = open(port_file).read().split()[0]

        def page_target():
            with urllib.request.urlopen(f"http://127.0.0.1:{devtools_port}/json/list",
                                        timeout=5) as r:
                pages = [t for t in json.load(r) if t.get("type") == "page"]
            return pages and pages[0]["webSocketDebuggerUrl"]
        cdp = DevTools(wait_for("a page target", page_target, 10))
        cdp.call("Page.enable")
        cdp.call("Page.navigate", url=url)

        # It draws the aircraft and the field, and the clock runs.
        state = "JSON.stringify(window.wingmanLive ? {frames: wingmanLive.frames, " \
                "drawn: wingmanLive.drawn, t: wingmanLive.frame && wingmanLive.frame.t_s, " \
                "cmd: wingmanLive.frame && wingmanLive.frame.aircraft.length ? " \
                "wingmanLive.frame.aircraft[0].cmd.heading_deg : null, " \
                "errors: wingmanLive.errors, posted: wingmanLive.posted} : null)"

        def get():
            v = cdp.eval(state)
            return json.loads(v) if v else None
        s = wait_for("the page to draw five aircraft and the field", lambda: (
            lambda v: v if v and v["drawn"]["aircraft"] == 5 and v["drawn"]["heat"] and
            v["frames"] > 10 else None)(get()), 30)
        if s["errors"]:
            fail(f"page errors: {s['errors']}")
        t0 = s["t"]
        s = wait_for("the clock to advance", lambda: (
            lambda v: v if v["t"] > t0 + 1.0 else None)(get()), 10)
        # Non-background pixels on the map: the drawing is really there.
        lit = cdp.eval("(() => { const c = document.getElementById('map'), g = c.getContext('2d')"
                       ".getImageData(0, 0, c.width, c.height).data; let n = 0;"
                       " for (let i = 0; i < g.length; i += 4) if (g[i] + g[i+1] + g[i+2] > 90) n++;"
                       " return n; })()")
        if lit < 2000:
            fail(f"the map has only {lit} lit pixels")

        # A heading change from the keyboard: the right arrow turns 10 degrees right.
        before = s["cmd"]
        cdp.key("ArrowRight", "ArrowRight", 39)
        want = ((before + 10 + 180) % 360) - 180

        def turned():
            v = get()
            if v["posted"] and not v["posted"][-1]["ok"]:
                fail(f"the command was refused: {v['posted'][-1]}")
            h = v["cmd"]
            return v if abs(((h - want + 180) % 360) - 180) < 1e-6 else None
        wait_for("the leader's commanded heading to follow the key", turned, 10)
        s = wait_for("the page to see its post answered", lambda: (
            lambda v: v if v["posted"] else None)(get()), 10)
        if not s["posted"][-1]["ok"] or "heading_deg" not in s["posted"][-1]["line"]:
            fail(f"unexpected post: {s['posted']}")
        print(f"heading {before:.1f} -> {s['cmd']:.1f} deg after the right arrow; "
              f"{s['frames']} frames; posted {s['posted'][-1]['line']!r}", flush=True)
        # An obstacle dropped with a click on the map, ahead of the formation.
        rect = json.loads(cdp.eval("JSON.stringify(document.getElementById('map')"
                                   ".getBoundingClientRect())"))
        x, y = rect["x"] + rect["width"] / 2 + 40, rect["y"] + rect["height"] / 2 - 120
        for kind in ("mousePressed", "mouseReleased"):
            cdp.call("Input.dispatchMouseEvent", type=kind, x=x, y=y, button="left",
                     clickCount=1)
        wait_for("the dropped obstacle in the frames", lambda: cdp.eval(
            "wingmanLive.frame.obstacles.length") == 1, 10)
        print("obstacle dropped: " + cdp.eval("wingmanLive.commands[wingmanLive.commands."
                                              "length - 1]"), flush=True)
        time.sleep(2.0)  # let the turn show
        shot = cdp.call("Page.captureScreenshot", format="png")
        png = os.path.join(out_dir, "live-page.png")
        with open(png, "wb") as f:
            f.write(base64.b64decode(shot["data"]))
        if os.path.getsize(png) < 20000:
            fail("the screenshot is suspiciously small")
        s = get()
        if s["errors"]:
            fail(f"page errors: {s['errors']}")
        print(f"PASS: screenshot {png}", flush=True)
    finally:
        for p in reversed(procs):
            p.send_signal(signal.SIGINT if p is procs[0] else signal.SIGTERM)
        for p in reversed(procs):
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
        shutil.rmtree(profile, ignore_errors=True)


if __name__ == "__main__":
    main()
