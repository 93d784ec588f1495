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


print("| campaign | variant | runs ok | P(collision) | P(obstacle contact), followers "
      "| P(nfz incursion), followers | min separation p1, m | time to formation p95, s (runs) |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for path in sys.argv[1:]:
    campaign, variant = os.path.basename(path)[:-len(".json")].split("--", 1)
    with open(path) as f:
        d = json.load(f)
    ev, m = d["events"], d["metrics"]
    ttf = m.get("time_to_formation_max_s", {})
    print(f"| {campaign} | {variant} | {d['statuses'].get('ok', 0)}/{d['runs']} "
          f"| {prob(ev, 'collision')} | {prob(ev, 'obstacle_contact | who=followers')} "
          f"| {prob(ev, 'nfz_incursion | who=followers')} "
          f"| {quantile(m, 'min_separation_m', 'p1')} "
          f"| {quantile(m, 'time_to_formation_max_s', 'p95')} ({ttf.get('n', 0)}) |")
