#!/usr/bin/env python3
"""Splits the runs of BASE.db that missed the arrow (scripts/formation-unreached-3d.sh): by
construction, when the same run with no intruder (FREE.db) needs longer than the arrow's window
to reach and hold it; else the avoidance's doing, with the delay the intruder cost (LONG.db, the
same run with the window lengthened, against FREE.db).

Usage: formation-unreached-3d.py BASE.db LONG.db FREE.db
"""
import collections
import math
import sqlite3
import sys


def load(path):
    db = sqlite3.connect("file:%s?mode=ro" % path, uri=True)
    shapes = collections.defaultdict(dict)
    for run, shape, commanded, reached in db.execute(  # the shapes ordered after the start
            "SELECT run_id, shape, commanded_s, reached_after_s FROM formations WHERE seq > 0"):
        shapes[run][shape] = (commanded, reached)
    events = collections.defaultdict(list)
    for row in db.execute("SELECT run_id, kind, who, start_s FROM events"):
        events[row[0]].append(row[1:])
    return shapes, events


def q(xs, p):
    xs = sorted(xs)
    return xs[max(0, math.ceil(p * len(xs)) - 1)]


def main():
    base, events = load(sys.argv[1])
    long, _ = load(sys.argv[2])
    free, _ = load(sys.argv[3])
    hold = 5.0  # metrics.formation_hold_s of the 3D scenario
    runs = sorted(base)
    window = {r: base[r]["line_astern_stepped"][0] - base[r]["arrow"][0] for r in runs}
    missed = [r for r in runs if base[r]["arrow"][1] is None]
    other = sum(1 for r in runs for s, (_, t) in base[r].items() if s != "arrow" and t is None)
    who = collections.Counter(e[1] for r in missed for e in events[r]
                              if e[0] == "formation_unreached")
    print("runs %d; arrow missed in %d (%s); other shapes missed: %d" %
          (len(runs), len(missed), ", ".join("%s %d" % kv for kv in sorted(who.items())), other))
    print("arrow's window (line astern's order - arrow's): min %.1f, p1 %.1f, p5 %.1f, p50 %.1f s" %
          (min(window.values()), q(window.values(), .01), q(window.values(), .05),
           q(window.values(), .5)))
    need = {r: free[r]["arrow"][1] for r in runs}
    t = [x for x in need.values() if x is not None]
    print("no intruder, long window: arrow reached in %d; time p1 %.1f, p50 %.1f, p95 %.1f, "
          "max %.1f s (+ %.0f s hold)" % (len(t), q(t, .01), q(t, .5), q(t, .95), max(t), hold))
    short = {r for r in runs if need[r] is None or need[r] + hold > window[r] + 1e-9}
    print("runs whose window is shorter than their intruder-free arrow + hold: %d (%.1f %%)" %
          (len(short), 100.0 * len(short) / len(runs)))
    a = [r for r in missed if r in short]
    b = [r for r in missed if r not in short]
    print("missed by construction (the window): %d; with time to spare but no intruder: %d" %
          (len(a), len(b)))
    if b:
        delay = [long[r]["arrow"][1] - need[r] for r in b if long[r]["arrow"][1] is not None]
        contact = sum(1 for r in b if any(
            e[0] == "obstacle_contact" and e[1] != "leader" and
            base[r]["arrow"][0] <= e[2] <= base[r]["line_astern_stepped"][0] for e in events[r]))
        print("  the intruder's delay (long - free): p50 %.1f, min %.1f, max %.1f s; never "
              "reached in the long window: %d; with a follower's contact in the window: %d" %
              (q(delay, .5), min(delay), max(delay),
               sum(1 for r in b if long[r]["arrow"][1] is None), contact))


main()
