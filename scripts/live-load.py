#!/usr/bin/env python3
"""Load on `wingman live`'s event stream (docs/LIVE.md, "Load"): starts the server on a free
port of 127.0.0.1 with the clock running (--no-wait --stay), opens N event-stream clients
that read everything and K slow clients that send their request and never read, all at
once, for a bounded time, then stops the server. Prints, per reading client, the frames
received per second (min, median, max over the clients that were admitted), how many were
refused with 503 (and how long the answer took), how many got no answer, the server's CPU,
and the simulation's pacing: the simulated time advanced per second of the server's wall
clock (the frames' t_s against wall_s) over the requested time scale (1.00 = on pace).

usage: scripts/live-load.py [--clients 50] [--slow 0] [--duration 8] [--time-scale 1]
                            [--config configs/paper/apf-2d-nofly.yaml] [--binary build/cli/wingman]
                            [--max-streams N] [--quiet]

Python standard library only (threads and raw sockets); only 127.0.0.1; at most 500 clients
and 120 s; the server is killed at the end whatever happens.
"""
import argparse
import os
import re
import signal
import socket
import statistics
import subprocess
import sys
import tempfile
import threading
import time
import types

ROOT = os.path.normpath(os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
HOST = "127.0.0.1"

p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
p.add_argument("--clients", type=int, default=50, help="event-stream clients that read")
p.add_argument("--slow", type=int, default=0, help="clients that send the request, never read")
p.add_argument("--duration", type=float, default=8.0, help="seconds of load (at most 120)")
p.add_argument("--time-scale", type=float, default=1.0)
p.add_argument("--config", default=os.path.join(ROOT, "configs", "paper", "apf-2d-nofly.yaml"))
p.add_argument("--binary", default=os.path.join(ROOT, "build", "cli", "wingman"))
p.add_argument("--max-streams", type=int, help="passed to the server as --max-streams")
p.add_argument("--quiet", action="store_true", help="no progress lines")
args = p.parse_args()
if not 0 <= args.clients <= 500 or not 0 <= args.slow <= 100 or args.clients + args.slow < 1:
    sys.exit("live-load: --clients in [0, 500], --slow in [0, 100], at least one client")
if not 0.5 <= args.duration <= 120:
    sys.exit("live-load: --duration in [0.5, 120] s")

FRAME = re.compile(rb"event: frame\ndata: (\{.*)", re.S)
T_S = re.compile(rb'"t_s":(-?[0-9.eE+-]+)')
WALL_S = re.compile(rb'"wall_s":(-?[0-9.eE+-]+)')
LAG_S = re.compile(rb'"lag_s":(-?[0-9.eE+-]+)')


def number(rx, data):
    m = rx.search(data)
    return float(m.group(1)) if m else None


class Reader(threading.Thread):
    """One event-stream client: counts `frame` events; keeps the first and the last."""

    def __init__(self, port, stop):
        super().__init__(daemon=True)
        self.port, self.stop = port, stop
        self.status = None  # the HTTP status, once the head is read
        self.answer_s = None  # connect to status line
        self.body = b""  # a refusal's body
        self.frames = 0
        self.first = self.last = None  # (receive time, frame data)
        self.t_head = None
        self.error = None
        self.closed = False  # the server ended the stream before the end

    def snapshot(self):
        keys = ("status", "answer_s", "body", "frames", "first", "last", "t_head", "error",
                "closed")
        return types.SimpleNamespace(**{k: getattr(self, k) for k in keys})

    def run(self):
        try:
            self.read()
        except OSError as e:
            self.error = str(e)

    def read(self):
        t0 = time.monotonic()
        s = socket.create_connection((HOST, self.port), timeout=2)
        s.sendall(f"GET /events HTTP/1.1\r\nHost: {HOST}:{self.port}\r\n"
                  "Accept: text/event-stream\r\n\r\n".encode())
        buf = b""
        while not self.stop.is_set():
            try:
                data = s.recv(65536)
            except socket.timeout:
                continue
            if not data:
                self.closed = True
                break
            buf += data
            if self.status is None:
                head_end = buf.find(b"\r\n\r\n")
                if head_end < 0:
                    continue
                self.status = int(buf.split(b" ", 2)[1])
                self.answer_s = time.monotonic() - t0
                self.t_head = time.monotonic()
                if self.status != 200:  # the body (its Content-Length), then hang up
                    m = re.search(rb"\r\ncontent-length: *([0-9]+)", buf[:head_end], re.I)
                    length = min(int(m.group(1)), 4096) if m else 4096
                    buf = buf[head_end + 4:]
                    s.settimeout(1)
                    try:
                        while len(buf) < length:
                            more = s.recv(4096)
                            if not more:
                                break
                            buf += more
                    except OSError:
                        pass
                    self.body = buf
                    break
                buf = buf[head_end + 4:]
            # SSE blocks end with a blank line; chunk-size lines fall between blocks.
            blocks = buf.split(b"\n\n")
            buf = blocks.pop()
            now = time.monotonic()
            for b in blocks:
                m = FRAME.search(b)
                if m:
                    self.frames += 1
                    if self.first is None:
                        self.first = (now, m.group(1))
                    self.last = (now, m.group(1))
        s.close()


class Slow(threading.Thread):
    """Sends the stream's request and never reads; at the end, whether the server hung up."""

    def __init__(self, port, stop):
        super().__init__(daemon=True)
        self.port, self.stop = port, stop
        self.error = None
        self.sock = None

    def run(self):
        try:
            self.sock = socket.create_connection((HOST, self.port), timeout=2)
            self.sock.sendall(f"GET /events HTTP/1.1\r\nHost: {HOST}:{self.port}\r\n\r\n".encode())
        except OSError as e:
            self.error = str(e)
        self.stop.wait()

    def dropped(self, deadline):
        """Drains what the server had sent: True when it closed the connection."""
        if self.sock is None:
            return None
        try:
            while time.monotonic() < deadline:
                self.sock.settimeout(max(0.01, deadline - time.monotonic()))
                if not self.sock.recv(1 << 20):
                    return True
        except OSError:
            pass
        return False


def cpu_s(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return float("nan")


def main():
    if not os.access(args.binary, os.X_OK):
        sys.exit(f"live-load: no program at {args.binary} (build first: scripts/build.sh)")
    cmd = [args.binary, "live", args.config, "--port", "0", "--host", HOST, "--no-wait",
           "--stay", "--time-scale", str(args.time_scale)]
    if args.max_streams is not None:
        cmd += ["--max-streams", str(args.max_streams)]
    err = tempfile.TemporaryFile()
    server = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=err)
    stop = threading.Event()
    try:
        port = None
        end = time.monotonic() + 20
        while port is None and time.monotonic() < end and server.poll() is None:
            time.sleep(0.05)
            err.seek(0)
            m = re.search(rb"open http://127\.0\.0\.1:([0-9]+)/", err.read())
            port = int(m.group(1)) if m else None
        if port is None:
            err.seek(0)
            sys.exit("live-load: the server did not start:\n" + err.read().decode(errors="replace"))
        readers = [Reader(port, stop) for _ in range(args.clients)]
        slow = [Slow(port, stop) for _ in range(args.slow)]
        print(f"live-load: {' '.join(cmd[1:])}: port {port}; {args.clients} readers and "
              f"{args.slow} slow clients for {args.duration:g} s", flush=True)
        cpu0 = cpu_s(server.pid)
        t0 = time.monotonic()
        for c in slow + readers:  # the slow ones first: they take their streams before the rest
            c.start()
        next_report = t0 + 2
        while time.monotonic() < t0 + args.duration:
            time.sleep(min(0.1, max(0.0, t0 + args.duration - time.monotonic())))
            if not args.quiet and time.monotonic() >= next_report:
                next_report += 2
                streaming = sum(1 for r in readers if r.frames > 0 and not r.closed)
                refused = sum(1 for r in readers if r.status == 503)
                print(f"  {time.monotonic() - t0:4.1f} s: {sum(r.frames for r in readers)} frames, "
                      f"{streaming} clients streaming, {refused} refused", flush=True)
        t_end = time.monotonic()
        cpu = cpu_s(server.pid) - cpu0
        # What each client had at the end: an answer that came after it does not count.
        seen = [r.snapshot() for r in readers]
        stop.set()
        for r in readers:
            r.join(timeout=3)
        dropped = [c.dropped(time.monotonic() + 1.0) for c in slow]
        report(seen, slow, dropped, t_end, cpu, t_end - t0)
        return 0
    finally:
        stop.set()
        if server.poll() is None:
            server.send_signal(signal.SIGINT)  # the rest flown unpaced, then it exits
            try:
                server.wait(timeout=15)
            except subprocess.TimeoutExpired:
                server.kill()
                server.wait()


def report(readers, slow, dropped, t_end, cpu, wall):
    admitted = [r for r in readers if r.status == 200]
    refused = [r for r in readers if r.status == 503]
    other = [r for r in readers if r.status not in (None, 200, 503)]
    silent = [r for r in readers if r.status is None]
    # Every client not refused, over the whole run (one that got no answer: 0 frames/s).
    waiting = [r for r in readers if r.status != 503]
    rates = sorted(r.frames / wall for r in waiting)
    if rates:
        print(f"frames/s per client not refused ({len(waiting)}): min {rates[0]:.1f}, "
              f"median {statistics.median(rates):.1f}, max {rates[-1]:.1f}; "
              f"under 20 frames/s: {sum(1 for x in rates if x < 20)}; "
              f"frames per client {min(r.frames for r in waiting)} to "
              f"{max(r.frames for r in waiting)}")
    if admitted:
        times = sorted(r.answer_s for r in admitted)
        print(f"admitted: {len(admitted)}, answered in {times[0] * 1e3:.0f} to "
              f"{times[-1] * 1e3:.0f} ms")
    if refused:
        times = sorted(r.answer_s for r in refused)
        body = refused[0].body.decode(errors="replace").strip().splitlines()
        print(f"refused with 503: {len(refused)}, answered in {times[0] * 1e3:.0f} to "
              f"{times[-1] * 1e3:.0f} ms ('{body[-1] if body else ''}')")
    else:
        print("refused with 503: 0")
    if other:
        print(f"other statuses: {sorted(r.status for r in other)}")
    print(f"no answer within the run: {len(silent)}"
          + (f" (errors: {sorted(set(r.error for r in silent if r.error))[:3]})"
             if any(r.error for r in silent) else ""))
    ended = sum(1 for r in admitted if r.closed)
    if ended:
        print(f"streams ended by the server during the run: {ended}")
    if slow:
        print(f"slow clients: {len(slow)}, hung up by the server by the end: "
              f"{sum(1 for d in dropped if d)}")
    print(f"server CPU: {cpu:.2f} s in {wall:.1f} s ({100 * cpu / wall:.0f} % of one core)")
    best = max(admitted, key=lambda r: r.frames, default=None)
    if best and best.frames >= 2:
        ta, tb = number(T_S, best.first[1]), number(T_S, best.last[1])
        wa, wb = number(WALL_S, best.first[1]), number(WALL_S, best.last[1])
        lag = number(LAG_S, best.last[1])
        if None not in (ta, tb, wa, wb) and wb > wa:
            pace = (tb - ta) / (wb - wa)
            print(f"pacing: {tb - ta:.2f} simulated s in {wb - wa:.2f} s of the server's clock: "
                  f"{pace / args.time_scale:.3f} of the time scale {args.time_scale:g}; lag at the "
                  f"end {lag if lag is not None else float('nan'):.3f} s")


if __name__ == "__main__":
    sys.exit(main())
