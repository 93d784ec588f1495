#!/usr/bin/env python3
"""Writes the sample of a certification store that a shipped certified config must give again
(tests/integration/tuned_test.cpp): every STEP-th run's status, metrics (exact, as hexadecimal
floats; NULL as nan) and its number of events of each kind, one `RUN NAME=VALUE` line each.

Usage: tuned-sample.py CERTIFICATION.db [STEP] > tests/data/tuned/NAME.sample
"""
import sqlite3
import sys


def main():
    db = sqlite3.connect("file:%s?mode=ro" % sys.argv[1], uri=True)
    step = int(sys.argv[2]) if len(sys.argv) > 2 else 500
    metrics = [r[0] for r in db.execute("SELECT value FROM meta WHERE key = 'metric_columns'")]
    metrics = metrics[0].split(",")
    for row in db.execute("SELECT run_id, status, %s FROM runs WHERE run_id %% ? = 0 ORDER BY run_id"
                          % ", ".join(metrics), (step,)):
        run = row[0]
        print("%d status=%s" % (run, row[1]))
        for name, v in zip(metrics, row[2:]):
            print("%d %s=%s" % (run, name, "nan" if v is None else float(v).hex()))
        for kind, n in db.execute("SELECT kind, count(*) FROM events WHERE run_id = ? GROUP BY kind "
                                  "ORDER BY kind", (run,)):
            print("%d events.%s=%d" % (run, kind, n))


main()
