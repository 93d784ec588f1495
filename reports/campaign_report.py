#!/usr/bin/python3
"""Writes a campaign report: one HTML page with the campaign's requirement verdicts, event
probabilities and metric quantiles with their 95 % intervals (from `wingman stats --json`),
the distribution of every metric, which dispersed values drive the worst outcomes, and the
worst runs replayed (bit-checked by `wingman replay`) and plotted, and why the events happen:
each event class by pair or aircraft, phase and circumstance, where its events are (in the
leader frame and on the map), which dispersed values drive it, and its worst event replayed.
With --compare, a second campaign (for example the same one flown with tuned gains) is drawn
beside the first.
Each class's circumstances are shown against their exposure too (the flight time during
which each held), with the rate ratio and its interval, so that a driver stands out from the
background (--no-exposure leaves that out).
Usage: campaign_report.py STORE.db OUTDIR [--compare OTHER.db] [--worst N] [--why-replays N]
[--wingman BIN] [--no-exposure] [--sensitivity DIR] [--estimate DIR]... [--falsify DIR]
With --sensitivity DIR (the output of `wingman sensitivity`), a section shows its Sobol indices
with their intervals beside the store's rank correlations.
With --estimate DIR, the results of `wingman estimate --out DIR`: the estimate and the levels
of its subset chain (threshold, conditional probability, runs per level).
With --falsify DIR, the section of a `wingman falsify` search: its margins, its count beside
random sampling's, and its most likely failures replayed."""

import argparse
import html
import json
import math
import os
import re
import sqlite3
import subprocess
import sys
import urllib.parse

import matplotlib

matplotlib.use("Agg")
import matplotlib.patches  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
METRICS = [  # (column, label, lower is worse)
    ("min_separation_m", "minimum separation, m", True),
    ("no_fly_min_clearance_m", "no-fly-zone clearance, m (negative: inside)", True),
    ("obstacle_min_clearance_m", "obstacle clearance, m", True),
    ("rms_formation_error_m", "RMS slot error, m", False),
    ("time_to_formation_max_s", "time to the last commanded formation, s", False),
    ("peak_bank_deg", "peak bank, deg", False),
    ("peak_load_factor", "peak load factor, g", False),
    ("saturation_fraction", "fraction of steps with an actuator saturated", False),
]
COLOURS = ["C0", "C3"]
# The event classes of `wingman stats` and the circumstances an event records, from the record
# schema (`wingman export --schema`, load_schema): (metric, kind in the events table, whose
# events the class counts: pairs, followers (the leader's own apart) or all), and the flags.
CLASSES = []
FLAGS = []
PHASES = {  # phase: colour (one campaign), marker (two campaigns, coloured by campaign)
    "avoidance": ("tab:red", "o"),
    "shape_change": ("tab:blue", "s"),
    "join_up": ("tab:green", "^"),
    "leader_turn": ("tab:orange", "D"),
    "steady": ("tab:gray", "v"),
}
DEEP = ("nfz_entry", "obstacle_contact")  # kinds whose worst is a depth (m) into an object
TOP_DRIVERS = 8


def load_schema(wingman):
    """CLASSES and FLAGS from the schema the program was built with."""
    out = subprocess.run([wingman, "export", "--schema"], check=True, capture_output=True,
                         text=True).stdout
    schema = json.loads(out)
    CLASSES[:] = [(c["metric"], c["kind"],
                   "pairs" if c["pair"] else c["default_who"] or "all")
                  for c in schema["event_classes"]]
    FLAGS[:] = [c["name"] for c in schema["circumstances"]]


def query(db, sql):
    cur = db.execute(sql)
    cols = [c[0] for c in cur.description]
    return [dict(zip(cols, r)) for r in cur]


class Campaign:
    def __init__(self, path, wingman):
        self.path = path
        db = sqlite3.connect("file:%s?mode=ro" % urllib.parse.quote(path), uri=True,
                             isolation_level=None)
        db.execute("BEGIN")  # one snapshot: a campaign may be writing the store meanwhile
        self.meta = dict(db.execute("SELECT key, value FROM meta"))
        self.rows = query(db, "SELECT * FROM runs ORDER BY run_id")
        has_events = db.execute("SELECT 1 FROM sqlite_master WHERE name = 'events'").fetchone()
        self.events = query(db, "SELECT * FROM events ORDER BY run_id, seq") if has_events else []
        db.close()
        self.simulated = [r for r in self.rows if r["steps"] is not None]  # as `wingman stats`
        # The store proves its contents first: SQLite's check, the campaign record's and every
        # row's checksum (`wingman verify`); a store that fails is not reported on.
        v = subprocess.run([wingman, "verify", path, "--replay", "0"], capture_output=True,
                           text=True)
        if v.returncode != 0:
            sys.exit("campaign_report.py: %s" % (v.stderr or v.stdout).strip())
        self.verified = v.stdout.strip()
        out = subprocess.run([wingman, "stats", path, "--json"], check=True, capture_output=True,
                             text=True).stdout
        self.stats = json.loads(out)
        self.name = self.meta.get("campaign_name", os.path.basename(path))

    def never(self, col):
        """Runs whose value of a censored metric (a time to formation) is "never", counted in
        this snapshot's rows as `wingman stats` counts them."""
        if not (self.stats["metrics"].get(col) or {}).get("never", 0):
            return 0
        return sum(1 for r in self.rows if r["status"] == "ok" and r["formations_commanded"] and
                   r["formations_reached"] < r["formations_commanded"])

    def values(self, col):
        """The finite values of ok runs; of a censored metric, those of the runs that reached
        every shape (the others are `never`, beyond every value)."""
        censored = self.never(col) > 0
        return [r[col] for r in self.rows if r["status"] == "ok" and r[col] is not None and
                not (censored and r["formations_reached"] < r["formations_commanded"])]


def ecdf_plot(campaigns, out):
    present = [m for m in METRICS if any(c.values(m[0]) for c in campaigns)]
    if not present:
        return False  # no run ended ok: nothing to draw
    cols = 2
    rows = math.ceil(len(present) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(13, 3.2 * rows), squeeze=False)
    for ax, (col, label, _) in zip(axes.flat, present):
        for c, colour in zip(campaigns, COLOURS):
            v = sorted(c.values(col))
            if not v:
                continue
            never = c.never(col)
            n = len(v) + never  # the never ones are beyond the plot: the curve ends below 1
            ax.step(v, [(i + 1) / n for i in range(len(v))], where="post", color=colour,
                    label="%s (n = %d%s)" % (c.name, n, ", %d never" % never if never else ""))
            st = c.stats["metrics"].get(col)
            if st and st["quantiles"]:
                for key, y in (("p1", 0.01), ("p50", 0.5), ("p95", 0.95)):
                    q = st["quantiles"][key]
                    if q["value"] is None:
                        continue
                    lo = q["lower95"] if q["lower95"] is not None else q["value"]
                    hi = q["upper95"] if q["upper95"] is not None else q["value"]
                    ax.errorbar([q["value"]], [y], xerr=[[q["value"] - lo], [hi - q["value"]]],
                                fmt="o", color=colour, ms=4, capsize=3)
        for c in campaigns[:1]:
            for g in c.stats.get("requirements", []):
                if g["metric"] == col:
                    for bound in (g["min"], g["max"]):
                        if bound is not None:
                            ax.axvline(bound, ls="--", color="k", lw=1)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of runs")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="lower right")
    for ax in list(axes.flat)[len(present):]:
        ax.axis("off")
    fig.suptitle("Distributions (runs ok); dots: 1, 50, 95 % quantiles with 95 % intervals; "
                 "dashed: requirements", fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return True


def events_plot(campaigns, out):
    names = list(campaigns[0].stats["events"].keys())
    fig, ax = plt.subplots(figsize=(9, 0.6 * len(names) + 1.5))
    for k, (c, colour) in enumerate(zip(campaigns, COLOURS)):
        for i, name in enumerate(names):
            e = c.stats["events"].get(name)
            if not e:
                continue
            y = i + (0.15 if k else -0.15) * (len(campaigns) > 1)
            ax.errorbar([e["probability"]], [y],
                        xerr=[[e["probability"] - e["lower95"]], [e["upper95"] - e["probability"]]],
                        fmt="o", color=colour, capsize=4, label=c.name if i == 0 else None)
            ax.annotate("%d/%d" % (e["events"], e["n"]), (e["upper95"], y), xytext=(4, -3),
                        textcoords="offset points", fontsize=7)
    ax.set_yticks(range(len(names)))
    ax.set_yticklabels(names)
    ax.invert_yaxis()
    ax.set_xlabel("probability per run, exact 95 % Clopper-Pearson interval")
    ax.set_xlim(left=0)
    ax.grid(True, axis="x", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def flat_dispersed(row):
    """Scalar drawn values of a run by key path (lists flattened as path[i])."""
    out = {}
    for k, v in json.loads(row["dispersed"] or "{}").items():
        if k.startswith("generated_"):
            continue
        if isinstance(v, (int, float)):
            out[k] = float(v)
        elif isinstance(v, list) and all(isinstance(x, (int, float)) for x in v):
            for i, x in enumerate(v):
                out["%s[%d]" % (k, i)] = float(x)
    return out


def ranks(xs):
    order = sorted(range(len(xs)), key=lambda i: xs[i])
    r = [0.0] * len(xs)
    i = 0
    while i < len(order):
        j = i
        while j + 1 < len(order) and xs[order[j + 1]] == xs[order[i]]:
            j += 1
        for k in range(i, j + 1):
            r[order[k]] = (i + j) / 2.0
        i = j + 1
    return r


def spearman(xs, ys):
    if len(xs) < 3:
        return float("nan")
    rx, ry = ranks(xs), ranks(ys)
    mx, my = sum(rx) / len(rx), sum(ry) / len(ry)
    sxy = sum((a - mx) * (b - my) for a, b in zip(rx, ry))
    sxx = sum((a - mx) ** 2 for a in rx)
    syy = sum((b - my) ** 2 for b in ry)
    return sxy / math.sqrt(sxx * syy) if sxx > 0 and syy > 0 else float("nan")


def sensitivity_plot(c, out):
    ok = [r for r in c.rows if r["status"] == "ok"]
    drawn = [flat_dispersed(r) for r in ok]
    keys = sorted({k for d in drawn for k in d})
    targets = [m for m in ("min_separation_m", "no_fly_min_clearance_m", "obstacle_min_clearance_m")
               if any(r[m] is not None for r in ok)]
    if not keys or not targets:
        return []
    table = []
    fig, axes = plt.subplots(1, len(targets), figsize=(6.5 * len(targets), 0.32 * len(keys) + 1.6),
                             squeeze=False)
    for ax, t in zip(axes.flat, targets):
        rho = []
        for k in keys:
            pairs = [(d[k], r[t]) for d, r in zip(drawn, ok) if k in d and r[t] is not None]
            rho.append(spearman([p[0] for p in pairs], [p[1] for p in pairs]) if pairs else float("nan"))
        ax.barh(range(len(keys)), [0 if math.isnan(x) else x for x in rho],
                color=["C3" if x < 0 else "C0" for x in rho])
        ax.set_yticks(range(len(keys)))
        ax.set_yticklabels(keys, fontsize=7)
        ax.invert_yaxis()
        ax.set_xlim(-1, 1)
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("Spearman rank correlation with %s" % t)
        ax.grid(True, axis="x", alpha=0.3)
        table.append((t, sorted(zip(keys, rho), key=lambda kv: -abs(kv[1]) if not math.isnan(kv[1]) else 0)[:3]))
    fig.suptitle("%s: which drawn values move the clearances (red: a larger value, a smaller clearance)"
                 % c.name, fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return table


# The sensitivity section (`wingman sensitivity CAMPAIGN --out DIR`, docs/ANALYSIS.md): the Sobol
# indices of DIR/result.json beside the store's rank correlations with the same output.
SOBOL_TARGET = {  # a requirement margin's event class: the metric column it moves with
    "collision": "min_separation_m",
    "separation_below_threshold": "min_separation_m",
    "nfz_incursion": "no_fly_min_clearance_m",
    "obstacle_contact": "obstacle_min_clearance_m",
}


def load_sobol(d):
    """The result of `wingman sensitivity --out DIR`."""
    path = os.path.join(d, "result.json")
    try:
        with open(path) as f:
            res = json.load(f)
    except (OSError, ValueError) as e:
        sys.exit("campaign_report.py: --sensitivity %s: no readable result.json (%s); run "
                 "`wingman sensitivity CAMPAIGN --metric M --runs N --out %s` first" % (d, e, d))
    if res.get("command") != "sensitivity" or "inputs" not in res:
        sys.exit("campaign_report.py: --sensitivity %s: %s is not a sensitivity result" % (d, path))
    return res


def sobol_rank_correlations(c, res):
    """Each Sobol input's Spearman rank correlation, over the store's ok runs, with the output's
    metric column (a dispersion's drawn value; None for a generator, the disturbances or an
    output without a column)."""
    out = res["output"]
    col = out["metric"] if out["kind"] == "metric" else SOBOL_TARGET.get(out["metric"], out["metric"])
    ok = [r for r in c.rows if r["status"] == "ok"]
    if not ok or col not in ok[0].keys():
        return col, {}
    drawn = [flat_dispersed(r) for r in ok]
    rho = {}
    for x in res["inputs"]:
        k = x["input"]
        pairs = [(d[k], r[col]) for d, r in zip(drawn, ok) if k in d and r[col] is not None]
        if pairs:
            rho[k] = spearman([p[0] for p in pairs], [p[1] for p in pairs])
    return col, rho


def sobol_plot(res, rho, col, out):
    """Horizontal bars: S1 and ST with their intervals, and the rank correlation beside."""
    inputs = res["inputs"]
    names = [x["input"] for x in inputs]
    y = list(range(len(names)))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(13, 0.3 * len(names) + 1.8), sharey=True,
                                 gridspec_kw={"width_ratios": [2, 1]})
    for off, key, colour, label in ((-0.18, "first", "C0", "first order S1"),
                                    (0.18, "total", "C1", "total order ST")):
        v = [x[key] for x in inputs]
        err = [[max(0.0, x[key] - x[key + "_lower"]) for x in inputs],
               [max(0.0, x[key + "_upper"] - x[key]) for x in inputs]]
        a1.barh([k + off for k in y], v, height=0.34, xerr=err, color=colour, label=label,
                error_kw={"lw": 0.8, "capsize": 2})
    a1.set_yticks(y)
    a1.set_yticklabels(names, fontsize=7)
    a1.invert_yaxis()
    a1.axvline(0, color="k", lw=0.8)
    a1.set_xlabel("Sobol index of %s (%s %d %% intervals)" % (
        res["what"], res["interval"], round(100 * res["confidence"])))
    a1.legend(fontsize=8, loc="lower right")
    a1.grid(True, axis="x", alpha=0.3)
    r = [rho.get(n) for n in names]
    a2.barh(y, [0 if v is None or math.isnan(v) else v for v in r],
            color=["C3" if v is not None and v < 0 else "C0" for v in r])
    for k, v in zip(y, r):
        if v is None:
            a2.text(0.03, k, "no value to rank", fontsize=7, va="center", color="0.4")
    a2.set_xlim(-1, 1)
    a2.axvline(0, color="k", lw=0.8)
    a2.set_xlabel("Spearman rank correlation with %s\n(the campaign store's runs)" % col)
    a2.grid(True, axis="x", alpha=0.3)
    fig.suptitle("%s: Sobol indices, N = %d (%d runs), beside rank correlations"
                 % (res["campaign"], res["n"], res["runs"]), fontsize=10)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def sobol_section(c, res, rho, col, png, d):
    """The section's HTML: what was estimated, the plot, and the table of every input."""
    h = ["<h2>Sobol sensitivity</h2>",
         "<p>%s from <code>%s</code>: first- and total-order Sobol indices of <b>%s</b> over the "
         "campaign's %d inputs (each dispersion, each generator's block, and the disturbances: "
         "the run id keying wind, noise and dropouts), a Saltelli design of N = %d base rows, "
         "%d runs, seed %d; estimators %s (first) and %s (total), %s %d %% intervals. Sum of "
         "S1: %.3f (1 minus it: the share of interactions). Mean %s, variance %s.</p>" % (
             html.escape(res["campaign"]), html.escape(os.path.join(d, "result.json")),
             html.escape(res["what"]), len(res["inputs"]), res["n"], res["runs"], res["seed"],
             res["estimators"]["first"], res["estimators"]["total"], res["interval"],
             round(100 * res["confidence"]), res["sum_first"], fmt(res["mean"]),
             fmt(res["variance"]))]
    if res.get("config_hash") != c.meta.get("config_hash"):
        h.append("<p><b>Note:</b> the sensitivity ran another campaign file (hash %s) than the "
                 "store's (%s): the rank correlations are the store's.</p>" % (
                     html.escape(str(res.get("config_hash"))),
                     html.escape(str(c.meta.get("config_hash")))))
    h.append("<img src='%s'>" % png)
    h.append("<table><tr><th>input</th><th>S1</th><th>95 %% interval</th><th>ST</th>"
             "<th>95 %% interval</th><th>Spearman &rho; with %s</th></tr>" % html.escape(col))
    for x in sorted(res["inputs"], key=lambda x: -x["total"]):
        r = rho.get(x["input"])
        h.append("<tr><td>%s</td><td>%.3f</td><td>[%.3f, %.3f]</td><td>%.3f</td>"
                 "<td>[%.3f, %.3f]</td><td>%s</td></tr>" % (
                     html.escape(x["input"]), x["first"], x["first_lower"], x["first_upper"],
                     x["total"], x["total_lower"], x["total_upper"],
                     "&ndash;" if r is None or math.isnan(r) else "%+.2f" % r))
    h.append("</table><p>A rank correlation sees a monotone effect of one drawn value; S1 the "
             "share of the variance an input explains alone, ST alone and with its interactions. "
             "A choice (a category), a generator's block and the disturbances have no drawn number to "
             "rank: the indices see them.</p>")
    return "\n".join(h)


def set_path(tree, path, value):
    steps = re.findall(r"([^.\[\]]+)|\[(\d+)\]", path)
    cur = tree
    for i, (key, idx) in enumerate(steps):
        last = i + 1 == len(steps)
        if idx:
            j = int(idx)
            if last:
                cur[j] = value
            else:
                cur = cur[j]
        else:
            if last:
                cur[key] = value
            else:
                cur = cur.setdefault(key, {})


def run_scenario(c, row, path):
    """The run's scenario as far as drawing needs: the base with its drawn values applied."""
    tree = yaml.safe_load(c.meta["scenario_text"])
    drawn = json.loads(row["dispersed"] or "{}")
    campaign = yaml.safe_load(c.meta.get("campaign_text", "")) or {}
    # Choice draws are stored as YAML texts; overrides come after the draws, as in SampleRun.
    drawn = {k: (yaml.safe_load(v) if isinstance(v, str) else v) for k, v in drawn.items()}
    for k, v in (campaign.get("overrides") or {}).items():
        drawn[k] = v
    for k, v in drawn.items():
        if k == "generated_obstacles":
            obs = tree.setdefault("world", {}).setdefault("obstacles", [])
            for north, east, alt, radius, tol, speed, course in v:
                o = {"north_m": north, "east_m": east, "altitude_m": alt, "radius_m": radius,
                     "tolerance_m": tol}
                if speed:
                    o["velocity_ned_mps"] = [speed * math.cos(math.radians(course)),
                                             speed * math.sin(math.radians(course)), 0.0]
                obs.append(o)
        elif not k.startswith("generated_"):
            try:
                set_path(tree, k, v)
            except (KeyError, IndexError, TypeError):
                pass
    with open(path, "w") as f:
        yaml.safe_dump(tree, f)


def worst_runs(c, n):
    picks = []
    for col in ("min_separation_m", "no_fly_min_clearance_m", "obstacle_min_clearance_m"):
        rows = sorted((r for r in c.rows if r[col] is not None), key=lambda r: r[col])
        for r in rows[:n]:
            if all(r["run_id"] != p[1]["run_id"] for p in picks):
                picks.append((col, r))
    failed = [r for r in c.rows if r["status"] != "ok"][:n]
    for r in failed:
        if all(r["run_id"] != p[1]["run_id"] for p in picks):
            picks.append(("status", r))
    return picks


def replay(c, k, picks, outdir, wingman):
    done = []
    for why, r in picks:
        rid = r["run_id"]
        trace = os.path.join(outdir, "c%d-run-%d.csv" % (k, rid))
        png = os.path.join(outdir, "c%d-run-%d.png" % (k, rid))
        p = subprocess.run([wingman, "replay", c.path, "--run", str(rid), "--trace", trace],
                           capture_output=True, text=True)
        verdict = "bit-identical" if p.returncode == 0 else "DIFFERS (exit %d)" % p.returncode
        samples = 0
        if os.path.exists(trace):
            with open(trace) as f:
                samples = sum(1 for _ in f) - 1
        if samples < 2:  # the run failed before it flew: nothing to plot
            done.append((why, r, verdict, None))
            continue
        scen = os.path.join(outdir, "c%d-run-%d-scenario.yaml" % (k, rid))
        run_scenario(c, r, scen)
        p = subprocess.run([sys.executable, os.path.join(HERE, "plot_trace.py"), trace, png,
                            "--scenario", scen, "--title",
                            "%s run %d (worst %s)" % (c.name, rid, why)])
        done.append((why, r, verdict, os.path.basename(png) if p.returncode == 0 else None))
    return done


def classes_with_events(campaigns):
    """The classes that `wingman stats` breaks down (it does for those with events) in either."""
    seen = {b["class"] for c in campaigns for b in c.stats.get("breakdown", [])}
    return [cl for cl in CLASSES if cl[0] in seen]


def leaders_own(counts, e):
    return counts == "followers" and e["a"] == 0


def severity(kind, counts, e):
    """Larger is worse: a pair's least distance, an incursion's depth, else the duration."""
    if counts == "pairs":
        col, sign = "worst", -1
    elif kind == "formation_unreached":
        col, sign = "final", 1  # the farthest from its slot when the window closed
    else:
        col, sign = ("worst" if kind in DEEP else "duration_s"), 1
    return -math.inf if e[col] is None else sign * e[col]


def describe(kind, counts, e):
    """An event in a few words, its worst figure named as severity ranks it."""
    if counts == "pairs":
        what = "least distance %s m" % fmt(e["worst"])
    elif kind in DEEP:
        what = "%s m deep in %s" % (fmt(e["worst"]), e["object"])
    elif kind == "formation_unreached":
        return "%s, %s m from its %s slot when the window closed at %s s (%s)" % (
            e["who"], fmt(e["final"]), e["object"], fmt(e["start_s"] + e["duration_s"]),
            e["phase"])
    else:
        what = "for %s s" % fmt(e["duration_s"])
    return "%s, %s at %s s (%s)" % (e["who"], what, fmt(e["worst_time_s"]), e["phase"])


def worst_event(c, kind, counts):
    """The class's worst event, the followers' before the leader's own."""
    return max((e for e in c.events if e["kind"] == kind),
               key=lambda e: (not leaders_own(counts, e), severity(kind, counts, e)), default=None)


def base_zones(c):
    world = (yaml.safe_load(c.meta["scenario_text"]) or {}).get("world") or {}
    return world.get("no_fly_zones") or []


def zones_dispersed(c):
    return any(k.startswith("world.no_fly_zones") for r in c.rows[:1]
               for k in json.loads(r["dispersed"] or "{}"))


def where_png(cls):
    return "why-where-%s.png" % cls


def where_plot(campaigns, cls, kind, counts, out):
    """The class's events at their worst instant: in the leader frame and on the map."""
    fig, (frame, world) = plt.subplots(1, 2, figsize=(15, 7))
    single = len(campaigns) == 1
    for k, c in enumerate(campaigns):
        groups = {}
        for e in c.events:
            if e["kind"] == kind:
                groups.setdefault((e["phase"], leaders_own(counts, e)), []).append(e)
        for (phase, own), g in sorted(groups.items()):
            colour, marker = PHASES.get(phase, ("k", "x"))
            if not single:
                colour = COLOURS[k]
            label = "%s%s%s: %d" % ("" if single else c.name + ", ", phase,
                                    " (the leader's own)" if own else "", len(g))
            style = dict(s=16, marker=marker, alpha=0.6, edgecolors=colour, label=label,
                         facecolors="none" if own else colour)
            frame.scatter([e["right_m"] for e in g], [e["forward_m"] for e in g], **style)
            world.scatter([e["east_m"] for e in g], [e["north_m"] for e in g], **style)
        for i, z in enumerate(base_zones(c)):
            world.add_patch(matplotlib.patches.Circle(
                (z["east_m"], z["north_m"]), z["radius_m"], fill=False, ls="--",
                color=COLOURS[k] if not single else "tab:red",
                label=None if i else "%sno-fly zones of the base scenario%s" % (
                    "" if single else c.name + ": ",
                    " (dispersed: each run's differs)" if zones_dispersed(c) else "")))
    frame.scatter([0], [0], marker="^", s=90, color="k", label="leader", zorder=0)
    frame.set_xlabel("right of the leader, m")
    frame.set_ylabel("forward of the leader, m")
    frame.set_title("leader frame (the leader at the origin, heading up)", fontsize=10)
    world.set_xlabel("east, m")
    world.set_ylabel("north, m")
    world.set_title("map", fontsize=10)
    for ax in (frame, world):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle("%s, %s events: where they are at their worst instant%s; %s" % (
        " vs ".join(c.name for c in campaigns), cls, " (a pair's midpoint)" if counts == "pairs"
        else "", "coloured by phase" if single else "coloured by campaign, marked by phase"),
        fontsize=11)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)


def drivers(c, kind, counts):
    """Every dispersed value's Spearman rank correlation, over the simulated runs, with the run
    having an event of the class (as the class counts them) and with the number it had."""
    per_run = {}
    for e in c.events:
        if e["kind"] == kind and not leaders_own(counts, e):
            per_run[e["run_id"]] = per_run.get(e["run_id"], 0) + 1
    drawn = [(flat_dispersed(r), per_run.get(r["run_id"], 0)) for r in c.simulated]
    out = {}
    for key in sorted({k for d, _ in drawn for k in d}):
        xs = [d[key] for d, _ in drawn if key in d]
        ns = [n for d, n in drawn if key in d]
        out[key] = (spearman(xs, [min(n, 1) for n in ns]), spearman(xs, ns))
    return out


def why_replays(campaigns, classes, worst, cap, outdir, wingman):
    """Each class's worst event in each campaign, its run replayed and plotted unless it was
    among the worst runs already; at most cap new replays. Returns {(k, class): (event,
    verdict, png)} and the new replays' results."""
    known = [{r["run_id"]: (verdict, png) for _, r, verdict, png in done} for _, done in worst]
    picks = [[] for _ in campaigns]
    chosen = {}
    for cls, kind, counts in classes:
        for k, c in enumerate(campaigns):
            e = worst_event(c, kind, counts)
            if e is None:
                continue
            chosen[(k, cls)] = e
            rid = e["run_id"]
            if rid not in known[k] and all(r["run_id"] != rid for _, r in picks[k]) and \
                    sum(map(len, picks)) < cap:
                run = next(r for r in c.rows if r["run_id"] == rid)
                picks[k].append(("%s, %s at %s s" % (kind, e["who"], fmt(e["worst_time_s"])), run))
    new = []
    for k, c in enumerate(campaigns):
        done = replay(c, k, picks[k], outdir, wingman)
        new += done
        known[k].update({r["run_id"]: (verdict, png) for _, r, verdict, png in done})
    skipped = ("not replayed (at most %d replays)" % cap, None)
    return {(k, cls): (e,) + known[k].get(e["run_id"], skipped)
            for (k, cls), e in chosen.items()}, new


def fmt(x, digits=4):
    if x is None:
        return "–"
    if isinstance(x, float):
        return "%.*g" % (digits, x)
    return str(x)


def metric_table(campaigns):
    h = ["<table><tr><th>metric</th>"]
    for c in campaigns:
        h.append("<th>%s: n</th><th>mean [95 %%]</th><th>p1 [95 %%]</th><th>p50</th>"
                 "<th>p95 [95 %%]</th><th>min</th><th>max</th>" % html.escape(c.name))
    h.append("</tr>")
    for col, label, _ in METRICS:
        if not any(c.stats["metrics"].get(col, {}).get("n") for c in campaigns):
            continue
        h.append("<tr><td>%s</td>" % html.escape(label))
        for c in campaigns:
            m = c.stats["metrics"].get(col, {"n": 0})
            if not m.get("n"):
                h.append("<td>0</td>" + "<td></td>" * 6)
                continue
            q = m["quantiles"]
            never = m.get("never", 0)
            # A censored metric's null quantile is "never"; its mean is of the runs that
            # reached every shape.
            f = (lambda x: "never" if x is None else fmt(x)) if never else fmt
            n = "%d (%d never)" % (m["n"], never) if never else "%d" % m["n"]
            h.append("<td>%s</td><td>%s [%s, %s]</td><td>%s [%s, %s]</td><td>%s</td>"
                     "<td>%s [%s, %s]</td><td>%s</td><td>%s</td>" % (
                         n, fmt(m["mean"]), fmt(m["mean_lower95"]), fmt(m["mean_upper95"]),
                         f(q["p1"]["value"]), f(q["p1"]["lower95"]), f(q["p1"]["upper95"]),
                         f(q["p50"]["value"]), f(q["p95"]["value"]), f(q["p95"]["lower95"]),
                         f(q["p95"]["upper95"]), f(m["min"]), f(m["max"])))
        h.append("</tr>")
    h.append("</table>")
    return "".join(h)


def requirement_table(campaigns):
    reqs = campaigns[0].stats.get("requirements", [])
    if not reqs:
        return "<p>The campaign states no requirements.</p>"
    h = ["<table><tr><th>requirement</th>"]
    h += ["<th>%s</th>" % html.escape(c.name) for c in campaigns]
    h.append("</tr>")
    for i, g in enumerate(reqs):
        bound = (">= %s" % fmt(g["min"])) if g["min"] is not None else ""
        bound += (" <= %s" % fmt(g["max"])) if g["max"] is not None else ""
        h.append("<tr><td>%s %s %s</td>" % (html.escape(g["metric"]), html.escape(g["stat"]),
                                            html.escape(bound)))
        for c in campaigns:
            same = [x for x in c.stats.get("requirements", [])
                    if (x["metric"], x["stat"], x["min"], x["max"]) ==
                    (g["metric"], g["stat"], g["min"], g["max"])]
            x = same[0] if same else None
            if x is None:
                h.append("<td></td>")
            else:
                # A known null value is a censored time's "never" (the gate's text says so).
                value = "never" if x["known"] and x["value"] is None else fmt(x["value"])
                h.append('<td class="%s">%s %s</td>' % ("pass" if x["pass"] else "fail",
                                                       "PASS" if x["pass"] else "FAIL", value))
        h.append("</tr>")
    h.append("</table>")
    return "".join(h)


def class_rows(c, cls):
    """{(by, selector): figures} of `wingman stats`: the class's own rows, then its breakdown."""
    out = {("class", e["selector"]): e for e in c.stats["events"].values() if e["class"] == cls}
    for b in c.stats.get("breakdown", []):
        if b["class"] == cls:
            out.update({(b["by"], e["selector"]): e for e in b["rows"]})
    return out


def breakdown_table(campaigns, cls, counts):
    figures = [class_rows(c, cls) for c in campaigns]
    keys = list(dict.fromkeys(k for f in figures for k in f))  # first campaign's order
    # Circumstances that never held at an event's start say nothing; the leader's own go last.
    keys = [k for k in keys if k[0] != "while" or any(f.get(k, {}).get("events") for f in figures)]
    dims = list(dict.fromkeys(by for by, _ in keys))
    keys.sort(key=lambda k: ("who=leader" in k[1].split(), dims.index(k[0])))
    h = ["<table><tr><th>by</th><th>selection</th>"]
    h += ["<th>%s: runs with one</th><th>P [95 %%]</th><th>events</th>" % html.escape(c.name)
          for c in campaigns]
    h.append("</tr>")
    leader = False
    for by, sel in keys:
        if "who=leader" in sel.split() and not leader:
            leader = True
            h.append("<tr><th colspan='%d' class='leader'>The leader's own events, apart: the "
                     "manned leader's track is never the followers' fault</th></tr>"
                     % (2 + 3 * len(campaigns)))
        h.append("<tr%s><td>%s</td><td>%s</td>" % (" class='leader'" if leader else "", by,
                                                   html.escape(sel or "all")))
        for c, f in zip(campaigns, figures):
            e = f.get((by, sel))
            if e is None:  # no such event in this campaign
                h.append("<td>0/%d</td><td>0</td><td>0</td>" % len(c.simulated))
            else:
                h.append("<td>%d/%d</td><td>%s [%s, %s]</td><td>%d</td>" % (
                    e["events"], e["n"], fmt(e["probability"]), fmt(e["lower95"]),
                    fmt(e["upper95"]), e["count"]))
        h.append("</tr>")
    h.append("</table>")
    if counts == "followers" and any(by in ("phase", "while") and "who=" not in sel
                                     for by, sel in keys):
        h.append("<p>The phase and circumstance rows without a who= count every aircraft's "
                 "events, the leader's own included.</p>")
    return "".join(h)


def drivers_table(campaigns, kind, counts):
    rho = [drivers(c, kind, counts) for c in campaigns]

    def strength(key):  # the largest |rho| with an event over the campaigns
        return max((abs(r[key][0]) for r in rho if key in r and not math.isnan(r[key][0])),
                   default=0.0)

    keys = sorted({k for r in rho for k in r}, key=lambda k: -strength(k))[:TOP_DRIVERS]
    if not keys:
        return "<p>The campaign disperses no numeric value.</p>"
    h = ["<p>Spearman rank correlation over the simulated runs of each dispersed value with the "
         "run having an event of the class%s, and with the number it had; the %d strongest. "
         "Positive: a larger value, more events.</p><table><tr><th>dispersed value</th>" % (
             " (the followers' only)" if counts == "followers" else "", TOP_DRIVERS)]
    h += ["<th>%s: &rho; with an event</th><th>&rho; with the count</th>" % html.escape(c.name)
          for c in campaigns]
    h.append("</tr>")
    for key in keys:
        h.append("<tr><td>%s</td>%s</tr>" % (html.escape(key), "".join(
            "<td>%s</td><td>%s</td>" % tuple("–" if math.isnan(x) else "%+.2f" % x
                                             for x in r.get(key, (math.nan, math.nan)))
            for r in rho)))
    h.append("</table>")
    return "".join(h)


def worst_event_table(campaigns, cls, kind, counts, worst_events):
    h = ["<table><tr><th>campaign</th><th>run</th><th>event</th><th>leader frame "
         "(forward, right, below), m</th><th>at its start</th><th>replay</th></tr>"]
    plots = []
    for k, c in enumerate(campaigns):
        if (k, cls) not in worst_events:
            continue
        e, verdict, png = worst_events[(k, cls)]
        flags = [f for f in FLAGS if e[f]] + ["link age %s s" % fmt(e["link_age_s"])]
        h.append("<tr><td>%s</td><td>%d</td><td>%s</td><td>%s, %s, %s</td><td>%s</td>"
                 "<td class='%s'>%s</td></tr>" % (
                     html.escape(c.name), e["run_id"], html.escape(describe(kind, counts, e)),
                     fmt(e["forward_m"]), fmt(e["right_m"]), fmt(e["below_m"]),
                     html.escape(", ".join(flags)), "pass" if verdict == "bit-identical"
                     else "fail" if verdict.startswith("DIFFERS") else "", html.escape(verdict)))
        if png:
            plots.append("<p>%s run %d</p><img src='%s'>" % (html.escape(c.name), e["run_id"], png))
    h.append("</table>")
    return "".join(h + plots)


EXPOSURE_UNITS = {"pair_s": "pair-seconds", "follower_s": "follower-seconds",
                  "aircraft_s": "aircraft-seconds"}


def class_exposure(c, cls):
    """The class's circumstances against its exposure (`wingman stats --json`'s exposure)."""
    return next((x for x in c.stats.get("exposure", []) if x["class"] == cls), None)


def ratio_text(r):
    """A rate ratio and its interval; null beside defined is +inf."""
    if not r["defined"]:
        return "–"
    v = [("inf" if r[k] is None else fmt(r[k], 3)) for k in ("rate_ratio", "lower95", "upper95")]
    return "%s [%s, %s]" % tuple(v)


def exposure_table(campaigns, cls):
    """Each circumstance's and phase's share of the class's events beside its share of the
    exposure, and the rate ratio with its exact 95 % interval; a driver (interval above 1) in
    red, a circumstance with fewer events than its exposure (below 1) in green."""
    xs = [class_exposure(c, cls) for c in campaigns]
    if not any(xs):
        return "<p>No exposure in these stores.</p>"
    names = [r["circumstance"] for x in xs if x for r in x["rows"]]
    names = list(dict.fromkeys(names))
    units = {x["unit"] for x in xs if x}
    h = ["<p>Against exposure (%s: the flight time during which each held, sampled at every link "
         "tick): the share of the events that had it at their start beside the share of the "
         "exposure, and the rate ratio, events per exposure with it over without it (exact 95 %% "
         "interval, conditional binomial). A circumstance that holds all the time explains "
         "nothing (no ratio), and one that holds for 99 %% of it or more is background "
         "(<span class='background'>grey</span>: what is left without it, typically the "
         "first tick of every run, is too particular to compare with); one whose interval is "
         "above 1 drives the events (<span class='fail'>red</span>), below 1 goes with fewer "
         "(<span class='pass'>green</span>).</p>" % html.escape(
             ", ".join(EXPOSURE_UNITS.get(u, u) for u in sorted(units)))]
    h.append("<table><tr><th>circumstance</th>")
    h += ["<th>%s: events with it</th><th>exposure with it</th><th>rate ratio [95 %%]</th>"
          % html.escape(c.name) for c in campaigns]
    h.append("</tr>")
    for name in names:
        cells = []
        shown = False
        for x in xs:
            r = next((r for r in x["rows"] if r["circumstance"] == name), None) if x else None
            if r is None:
                cells.append("<td></td><td></td><td></td>")
                continue
            shown = shown or r["events"] > 0 or r["exposure_s"] > 0
            cls_ = (" class='fail'" if r["driver"] else " class='pass'" if r["below"] else
                    " class='background'" if r.get("background") else "")
            cells.append("<td>%d of %d = %s %%</td><td>%s %%</td><td%s>%s</td>" % (
                r["events"], x["events"], fmt(100 * r["event_share"], 3),
                fmt(100 * r["exposure_share"], 3), cls_, ratio_text(r)))
        if shown:  # never held and never had: says nothing
            h.append("<tr><td>%s</td>%s</tr>" % (html.escape(name), "".join(cells)))
    h.append("</table>")
    return "".join(h)


def why_section(campaigns, classes, worst_events, exposure=True):
    h = ["<h2>Why: the events by pair, phase and circumstance</h2>"]
    if not classes:
        return h[0] + "<p>No events in any run: nothing to explain.</p>"
    h.append("<p>Runs with at least one event of each selection (exact 95 % Clopper-Pearson "
             "intervals, from <code>wingman stats</code>); a selection absent from a campaign "
             "had no such event there (0 of its simulated runs). Circumstances are those at "
             "the event's start; those that never held are left out.</p>")
    for cls, kind, counts in classes:
        h.append("<h3>%s</h3>" % cls + breakdown_table(campaigns, cls, counts))
        if exposure:
            h.append("<h4>Against exposure</h4>" + exposure_table(campaigns, cls))
        h.append("<h4>Where</h4><img src='%s'>" % where_png(cls))
        h.append("<h4>Drivers</h4>" + drivers_table(campaigns, kind, counts))
        h.append("<h4>The worst event, replayed</h4>" +
                 worst_event_table(campaigns, cls, kind, counts, worst_events))
    return "".join(h)


def estimate_plot(results, out):
    """Each subset chain's levels: the threshold of each level against the probability of
    its region (the product of the conditional probabilities so far), log scale."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for k, (d, r) in enumerate(results):
        p, xs, ys = 1.0, [], []
        for lv in r["levels"]:
            p *= lv["conditional_probability"] or 0.0
            xs.append(lv["threshold"])
            ys.append(p)
        ax.plot(xs, ys, "o-", color="C%d" % k, label="P(%s)" % r["event"])
    ax.set_yscale("log")
    ax.set_xlabel("level threshold (the margin's bound)")
    ax.set_ylabel("P(margin <= threshold)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)


def estimate_section(dirs, outdir):
    """`wingman estimate` results (DIR/result.json, docs/ANALYSIS.md): the estimate with its
    CoV, interval and cost, and the levels of the subset chain."""
    results = []
    for d in dirs:
        with open(os.path.join(d, "result.json")) as f:
            results.append((d, json.load(f)))
    h = ["<h2>Rare-event estimates (wingman estimate)</h2>"]
    for d, r in results:
        h.append("<h3>P(%s), %s: %s</h3><p>P = %s, CoV %s, 95 %% interval %s .. %s (%s), %d runs"
                 "%s; from %s</p>" % (
                     html.escape(r["event"]), html.escape(r["options"]["method"]),
                     html.escape(r["campaign"]), fmt(r["probability"]), fmt(r["cov"], 3),
                     fmt(r["lower95"]), fmt(r["upper95"]), html.escape(r["interval"]), r["runs"],
                     "" if r["reached"] else " (the event was not reached)",
                     html.escape(os.path.join(d, "result.json"))))
        h.append("<table><tr><th>level</th><th>threshold</th><th>conditional probability</th>"
                 "<th>P so far</th><th>runs</th><th>acceptance</th><th>gamma</th><th>CoV</th></tr>")
        p = 1.0
        for lv in r["levels"]:
            p *= lv["conditional_probability"] or 0.0
            h.append("<tr><td>%d</td><td>%s</td><td>%s</td><td>%s</td><td>%d</td><td>%s</td>"
                     "<td>%s</td><td>%s</td></tr>" % (
                         lv["level"], fmt(lv["threshold"]), fmt(lv["conditional_probability"]),
                         fmt(p), lv["runs"], fmt(lv["acceptance"], 3), fmt(lv["gamma"], 3),
                         fmt(lv["cov"], 3)))
        h.append("</table>")
    estimate_plot(results, os.path.join(outdir, "estimate.png"))
    h.append("<img src='estimate.png'>")
def falsify_plot(d, out):
    """The margin of every run `wingman falsify` flew (DIR/result.json), restarts marked."""
    r = json.load(open(os.path.join(d, "result.json")))
    m = [float(v) if not isinstance(v, str) else (math.inf if v == "inf" else -math.inf)
         for v in r["margins"]]
    finite = sorted(v for v in m if math.isfinite(v))
    if not finite:
        return r, None
    lo, hi = finite[0], finite[int(0.95 * (len(finite) - 1))]
    fig, ax = plt.subplots(figsize=(10, 3.6))
    xs = range(1, len(m) + 1)
    ok = [(x, v) for x, v in zip(xs, m) if math.isfinite(v) and v > 0]
    bad = [(x, max(v, lo)) for x, v in zip(xs, m) if v <= 0]
    ax.plot([x for x, _ in ok], [v for _, v in ok], ".", ms=3, color="C0", label="kept")
    if bad:
        ax.plot([x for x, _ in bad], [v for _, v in bad], "o", ms=4, color="C3", label="violated")
    for rs in r["restarts"][1:]:
        ax.axvline(rs["first_run"] + 0.5, color="#aaa", lw=0.8)
    ax.axhline(0, color="k", lw=0.8)
    ax.set_ylim(min(lo, 0) - 0.05 * (hi - lo + 1e-9), hi + 0.05 * (hi - lo + 1e-9))
    ax.set_xlabel("run (evaluation) of the search; grey lines: CMA-ES restarts")
    ax.set_ylabel("margin")
    ax.set_title("falsify: " + r["requirement"]["text"], fontsize=10)
    ax.legend(loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return r, os.path.basename(out)


def falsify_section(d, r, png, wingman):
    """The search's counts beside random sampling's, and its top failures replayed."""
    h = ["<h2>Falsification</h2>"]
    h.append("<p>%s: %s, %d runs (CMA-ES, %d starts, seed %s), first failure after %s runs, "
             "%d failures; least margin %s (run %d).</p>" % (
                 html.escape(d), html.escape(r["requirement"]["text"]), r["evaluations"],
                 len(r["restarts"]), r["options"]["seed"], r["first_failure"] or "none",
                 r["failures"], fmt(r["least_margin"]["margin"]), r["least_margin"]["run"]))
    b = r.get("baseline")
    if b:
        if b["failures"]:
            h.append("<p>Random sampling (%s): first failure after %d runs; %d in %d, p = %s "
                     "[%s, %s]: on average 1/p = %.0f runs to a first failure.</p>" % (
                         html.escape(b["source"]), b["first_failure"], b["failures"], b["runs"],
                         fmt(b["p"], 3), fmt(b["p_lower95"], 3), fmt(b["p_upper95"], 3),
                         1 / b["p"]))
        else:
            h.append("<p>Random sampling (%s): none in %d; p &le; %s, at least %.0f runs on "
                     "average.</p>" % (html.escape(b["source"]), b["runs"],
                                       fmt(b["p_upper95"], 3), 1 / b["p_upper95"]))
    if png:
        h.append("<img src='%s'>" % png)
    h.append("<table><tr><th>rank</th><th>run</th><th>log density</th><th>margin</th>"
             "<th>events</th><th>scenario</th><th>replay</th></tr>")
    for f in r["top"]:
        p = subprocess.run([wingman, "replay", os.path.join(d, "runs.db"), "--run",
                            str(f["run"])], capture_output=True, text=True)
        verdict = "bit-identical" if p.returncode == 0 else "DIFFERS (exit %d)" % p.returncode
        h.append("<tr><td>%d</td><td>%d</td><td>%.3f</td><td>%s</td><td>%s</td><td>%s</td>"
                 "<td class='%s'>%s</td></tr>" % (
                     f["rank"], f["run"], f["log_density"], fmt(f["margin"]),
                     html.escape(f["signature"]), html.escape(f["scenario"]),
                     "pass" if p.returncode == 0 else "fail", verdict))
    h.append("</table>")
    return "\n".join(h)


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("store")
    ap.add_argument("outdir")
    ap.add_argument("--compare", help="a second campaign store drawn beside the first")
    ap.add_argument("--worst", type=int, default=2, help="worst runs replayed per clearance")
    ap.add_argument("--why-replays", type=int, default=4,
                    help="at most this many more replays: each event class's worst event")
    ap.add_argument("--wingman", default=os.path.join(HERE, "..", "build", "cli", "wingman"))
    ap.add_argument("--no-exposure", action="store_true",
                    help="leave out the why-section's circumstances against their exposure")
    ap.add_argument("--sensitivity", metavar="DIR",
                    help="a `wingman sensitivity --out DIR`: its Sobol indices beside the ranks")
    ap.add_argument("--estimate", action="append", default=[],
                    help="a `wingman estimate --out` directory (repeatable): its levels")
    ap.add_argument("--falsify", help="a `wingman falsify` --out directory: its section")
    a = ap.parse_args()
    os.makedirs(a.outdir, exist_ok=True)
    load_schema(a.wingman)
    campaigns = [Campaign(a.store, a.wingman)]
    if a.compare:
        campaigns.append(Campaign(a.compare, a.wingman))
    have_distributions = ecdf_plot(campaigns, os.path.join(a.outdir, "distributions.png"))
    events_plot(campaigns, os.path.join(a.outdir, "events.png"))
    sens = []
    for k, c in enumerate(campaigns):
        t = sensitivity_plot(c, os.path.join(a.outdir, "sensitivity-%d.png" % k))
        sens.append((c, t, "sensitivity-%d.png" % k))
    worst = []
    for k, c in enumerate(campaigns):
        worst.append((c, replay(c, k, worst_runs(c, a.worst), a.outdir, a.wingman)))
    classes = classes_with_events(campaigns)
    for cls, kind, counts in classes:
        where_plot(campaigns, cls, kind, counts, os.path.join(a.outdir, where_png(cls)))
    worst_events, why_done = why_replays(campaigns, classes, worst, a.why_replays, a.outdir,
                                         a.wingman)

    title = "Campaign report: " + " vs ".join(c.name for c in campaigns)
    h = ["<!doctype html><html><head><meta charset='utf-8'><title>%s</title><style>"
         "body{font-family:sans-serif;max-width:1300px;margin:auto}"
         "table{border-collapse:collapse;font-size:13px}td,th{border:1px solid #ccc;padding:3px 6px}"
         ".pass{background:#dfd}.fail{background:#fdd}.background{background:#eee}"
         ".leader{background:#eef}img{max-width:100%%}"
         "</style></head><body>"
         % html.escape(title), "<h1>%s</h1>" % html.escape(title)]
    h.append("<table><tr><th></th>%s</tr>" % "".join("<th>%s</th>" % html.escape(c.name) for c in campaigns))
    for key in ("campaign_file", "runs", "seed", "config_hash", "git_revision", "host", "created_utc",
                "last_finished_utc"):
        h.append("<tr><td>%s</td>%s</tr>" % (key, "".join(
            "<td>%s</td>" % html.escape(str(c.meta.get(key, ""))) for c in campaigns)))
    h.append("<tr><td>store verified</td>%s</tr>" % "".join(
        "<td>%s</td>" % html.escape(c.verified) for c in campaigns))
    h.append("<tr><td>statuses</td>%s</tr>" % "".join(
        "<td>%s</td>" % html.escape(", ".join("%d %s" % (v, k) for k, v in c.stats["statuses"].items()))
        for c in campaigns))
    h.append("</table>")
    h.append("<h2>Requirements</h2>" + requirement_table(campaigns))
    h.append("<h2>Events</h2><img src='events.png'><p>Why they happen: the last section.</p>")
    h.append("<h2>Metrics</h2>" + metric_table(campaigns) +
             ("<img src='distributions.png'>" if have_distributions else "<p>No run ended ok.</p>"))
    h.append("<h2>What drives the clearances</h2>")
    for c, t, png in sens:
        if t:
            h.append("<p>%s: strongest rank correlations: %s</p><img src='%s'>" % (
                html.escape(c.name), html.escape("; ".join(
                    "%s: %s" % (target, ", ".join("%s %+.2f" % kv for kv in top)) for target, top in t)),
                png))
    if a.sensitivity:
        res = load_sobol(a.sensitivity)
        col, rho = sobol_rank_correlations(campaigns[0], res)
        sobol_plot(res, rho, col, os.path.join(a.outdir, "sobol.png"))
        h.append(sobol_section(campaigns[0], res, rho, col, "sobol.png", a.sensitivity))
    h.append("<h2>Worst runs, replayed</h2>")
    for c, done in worst:
        h.append("<h3>%s</h3><table><tr><th>run</th><th>worst in</th><th>status</th>"
                 "<th>min separation, m</th><th>no-fly clearance, m</th><th>obstacle clearance, m</th>"
                 "<th>replay</th><th>drawn values</th></tr>" % html.escape(c.name))
        for why, r, verdict, _ in done:
            h.append("<tr><td>%d</td><td>%s</td><td>%s</td><td>%s</td><td>%s</td><td>%s</td>"
                     "<td class='%s'>%s</td><td style='font-size:11px'>%s</td></tr>" % (
                         r["run_id"], why, html.escape(r["status"]), fmt(r["min_separation_m"]),
                         fmt(r["no_fly_min_clearance_m"]), fmt(r["obstacle_min_clearance_m"]),
                         "pass" if verdict == "bit-identical" else "fail", verdict,
                         html.escape(r["dispersed"] or "")))
        h.append("</table>")
        for why, r, verdict, png in done:
            if png:
                h.append("<p>run %d (%s)</p><img src='%s'>" % (r["run_id"], why, png))
    h.append(why_section(campaigns, classes, worst_events, exposure=not a.no_exposure))
    if a.estimate:
        h.append(estimate_section(a.estimate, a.outdir))
    if a.falsify:
        r, png = falsify_plot(a.falsify, os.path.join(a.outdir, "falsify.png"))
        h.append(falsify_section(a.falsify, r, png, a.wingman))
    h.append("<p>Generated by reports/campaign_report.py from %s.</p></body></html>"
             % html.escape(", ".join(c.path for c in campaigns)))
    with open(os.path.join(a.outdir, "report.html"), "w") as f:
        f.write("\n".join(h))
    replayed = [x for _, d in worst for x in d] + why_done
    fails = sum(1 for x in replayed if x[2] != "bit-identical")
    print("report: %s (%d runs replayed, %d differ)" % (
        os.path.join(a.outdir, "report.html"), len(replayed), fails))
    return 1 if fails else 0


if __name__ == "__main__":
    sys.exit(main())
