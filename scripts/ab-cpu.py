#!/usr/bin/env python3
"""A/B of two wingman-mc builds on a noisy machine: runs a campaign shard with A and B in
turn, N times each (the order alternating), on one core, and prints the minimum and median
user CPU time of each (wait4's, all threads) and B/A of both. Each run writes its own store
in a temporary directory. With --config-b, B flies that campaign instead (one build, two
campaigns: a law variant on against off).

usage: scripts/ab-cpu.py N A_MC B_MC [--shard 1/50] [--config FILE] [--config-b FILE] [--core 1]
"""
import argparse
import os
import statistics
import subprocess
import tempfile

p = argparse.ArgumentParser()
p.add_argument("n", type=int)
p.add_argument("a")
p.add_argument("b")
p.add_argument("--shard", default="1/50")
p.add_argument("--config", default=os.path.join(os.path.dirname(__file__), "..", "configs",
                                                "campaigns", "apf-2d-nofly-10k.yaml"))
p.add_argument("--config-b", default=None)
p.add_argument("--core", default="1")
args = p.parse_args()
times = {0: [], 1: []}
with tempfile.TemporaryDirectory() as tmp:
    for i in range(args.n):
        for k in (0, 1) if i % 2 == 0 else (1, 0):
            out = os.path.join(tmp, f"{i}-{k}.db")
            config = args.config_b if k == 1 and args.config_b else args.config
            cmd = ["taskset", "-c", args.core, (args.a, args.b)[k], "mc", config,
                   "--shard", args.shard, "--threads", "1", "--out", out, "--quiet"]
            proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
            _, status, usage = os.wait4(proc.pid, 0)
            if status != 0:
                raise SystemExit(f"{' '.join(cmd)}: exit status {status}")
            times[k].append(usage.ru_utime)
            os.remove(out)
a, b = times[0], times[1]
print(f"A min {min(a):.3f} med {statistics.median(a):.3f}  "
      f"B min {min(b):.3f} med {statistics.median(b):.3f}  "
      f"B/A min {min(b) / min(a):.3f} med {statistics.median(b) / statistics.median(a):.3f}")
