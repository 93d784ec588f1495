#!/usr/bin/env python3
"""Tabulates `wingman stats --json` outputs of law-variant probes (scripts/law-variant-probes.sh):
one Markdown row per store, named CAMPAIGN--VARIANT.json."""
import json
import os
import sys


def prob(ev, key):
    e = ev.get(key)
    if e is None:
        return "-"
    return f"{e['probability']:.3f} [{e['lower95']:.3f}, {e['upper95']:.3f}]"


def quantile(metrics, key, q):
    m = metrics.get(key)
    if not m or not m.get("n"):
        return "-"
    v = m["quantiles"][q]
    # A censored time's null is "never" (runs that never formed up, docs/MONTECARLO.md).
    f = lambda x: "never" if x is None else f"{x:.1f}"  # noqa: E731
    return f"{f(v['value'])} [{f(v['lower95'])}, {f(v['upper95'])}]"


def formation_time(metrics):
    """The censored time to formation: p50 and p95 with their intervals, and how many runs
    reached every shape they were ordered."""
    m = metrics.get("time_to_formation_max_s", {})
    if not m.get("n"):
        return "-"
    reached = m["n"] - m.get("never", 0)
    return (f"p50 {quantile(metrics, 'time_to_formation_max_s', 'p50')}, "
            f"p95 {quantile(metrics, 'time_to_formation_max_s', 'p95')} ({reached})")


print("| campaign | variant | runs ok | P(collision) | P(obstacle contact), followers "
      "| P(nfz incursion), followers | min separation p1, m "
      "| time to formation, s (runs reaching every shape) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for path in sys.argv[1:]:
    campaign, variant = os.path.basename(path)[:-len(".json")].split("--", 1)
    with open(path) as f:
        d = json.load(f)
    ev, m = d["events"], d["metrics"]
    print(f"| {campaign} | {variant} | {d['statuses'].get('ok', 0)}/{d['runs']} "
          f"| {prob(ev, 'collision')} | {prob(ev, 'obstacle_contact | who=followers')} "
          f"| {prob(ev, 'nfz_incursion | who=followers')} "
          f"| {quantile(m, 'min_separation_m', 'p1')} "
          f"| {formation_time(m)} |")
