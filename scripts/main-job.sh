#!/usr/bin/env bash
# The main job: installs dependencies, builds, checks the airframe's Level 1 handling
# qualities, runs a 10,000-run Monte-Carlo campaign on the paper's Sect. VII.C scenario
# (resuming it if the store exists) and prints its statistics and requirement verdicts, tunes
# flies the shipped certified gains (configs/tuned/apf-2d.yaml) with their verdicts, tunes the
# APF's twelve gains and radii against the campaign's requirements for a capped budget
# (40,000 simulated runs: the objective on 64 of the campaign's runs, the requirements raced
# on up to 4096, one progress line an evaluation; the choice among its two leading feasible
# candidates made on 10,000 fresh runs each; validated on 1024 others), and writes a
# report comparing the default gains with the certified ones (out/report/report.html). Then it flies the paper's three
# scenarios once each (Sect. V PID; Sect. VII.C 2D APF with a no-fly zone, also on the
# campaign's planned route; Sect. VIII.B 3D APF with a moving obstacle), writes their traces
# and plots them, and plots the 2D field at one instant. Output goes to out/ (or the
# directory in $1). WINGMAN_TUNE_MAX_EVALS and WINGMAN_TUNE_MAX_RUNS change the tuner's caps
# (CI lowers them); the uncapped tuning jobs are scripts/overnight.sh.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out}
bash scripts/install-deps.sh
bash scripts/build.sh
mkdir -p "$out"
wm=./build/cli/wingman
plot() { /usr/bin/python3 reports/plot_trace.py "$@"; }

$wm airframe --strict | tail -n 11
echo
campaign=configs/campaigns/apf-2d-nofly-10k.yaml
store="$out/apf-2d-nofly-10k.db"
rc=0
$wm mc "$campaign" --out "$store" --gate --junit "$out/apf-2d-nofly-10k-gate.xml" || rc=$?
case $rc in
  0) ;;
  1) echo "(the campaign's requirements are not all met by the default gains: see the gate above)" ;;
  *) exit "$rc" ;;
esac
echo
$wm stats "$store"
$wm stats "$store" --json > "$out/apf-2d-nofly-10k-stats.json"
echo
# The shipped certified gains (configs/tuned/apf-2d.yaml: the certification campaign itself,
# docs/TUNING.md "Certified configs"), flown and gated like any campaign.
tuned="$out/apf-2d-tuned.db"
rc=0
$wm mc configs/tuned/apf-2d.yaml --out "$tuned" --gate --junit "$out/apf-2d-tuned-gate.xml" || rc=$?
case $rc in
  0) ;;
  1) echo "(the shipped certified gains no longer meet every requirement: see the gate above)" ;;
  *) exit "$rc" ;;
esac
echo
tune_args=(--max-runs "${WINGMAN_TUNE_MAX_RUNS:-40000}")
[ -n "${WINGMAN_TUNE_MAX_EVALS:-}" ] && tune_args+=(--max-evaluations "$WINGMAN_TUNE_MAX_EVALS")
# The tuner at work, capped (the whole job, COBYLA's candidates to its tolerance, is
# scripts/overnight.sh's): it resumes from its journal (out/tune-apf-2d/journal.tsv; --fresh
# starts over) and validates its best on 1024 runs it never saw. At the default cap its best
# is the shipped certified config's (the same job and cap, the same bits), whose
# certification is the campaign flown above, so it is not certified again here.
$wm tune configs/tuning/apf-2d-gains.yaml --out "$out/tune-apf-2d" --no-certify "${tune_args[@]}"
/usr/bin/python3 reports/plot_tuning.py "$out/tune-apf-2d/tuning.json" "$out/tune-apf-2d/tuning.png"
echo
/usr/bin/python3 reports/campaign_report.py "$store" "$out/report" --compare "$tuned"
echo
$wm sim configs/paper/pid-formation.yaml --trace "$out/pid-formation.csv"
plot "$out/pid-formation.csv" "$out/pid-formation.png" --snapshots 0,30,60,90,120,200 \
  --title "Sect. V: PID formation (wall -> line astern in a 180 deg climbing turn -> echelon)"
echo
$wm sim configs/paper/apf-2d-nofly.yaml --trace "$out/apf-2d-nofly.csv"
plot "$out/apf-2d-nofly.csv" "$out/apf-2d-nofly.png" --snapshots 0,20,40,80,120,200 \
  --scenario configs/paper/apf-2d-nofly.yaml \
  --title "Sect. VII.C: 2D APF (wall -> vic, turn west past the no-fly zone -> box)"
$wm sim configs/paper/apf-2d-nofly-route.yaml --trace "$out/apf-2d-nofly-route.csv"
plot "$out/apf-2d-nofly-route.csv" "$out/apf-2d-nofly-route.png" --snapshots 0,20,50,100,130,200 \
  --scenario configs/paper/apf-2d-nofly-route.yaml \
  --title "Sect. VII.C flown on a route planned 600 m outside the zone (the campaign's nominal run)"
$wm field configs/paper/apf-2d-nofly.yaml --time 70 --follower 1 --out "$out/apf-2d-field-F1-70s.csv" \
  | sed -n 1p
/usr/bin/python3 reports/plot_field.py "$out/apf-2d-field-F1-70s.csv" "$out/apf-2d-field-F1-70s.png" \
  --title "F1's potential at t = 70 s (2D, no-fly zone to the left)"
echo
$wm sim configs/paper/apf-3d-moving-obstacle.yaml --trace "$out/apf-3d-moving-obstacle.csv"
plot "$out/apf-3d-moving-obstacle.csv" "$out/apf-3d-moving-obstacle.png" \
  --snapshots 0,20,40,60,100,140 --scenario configs/paper/apf-3d-moving-obstacle.yaml \
  --title "Sect. VIII.B: 3D APF (moving obstacle; wall -> arrow -> stepped line astern)"
