#!/usr/bin/env bash
# Why the 3D campaign's runs miss a shape (docs/MODEL.md, "Predictive avoidance"): flies the
# campaign's first RUNS runs with the law OVERRIDES (default: the paper's law) and two
# counterfactuals of the same runs (the same seed and draws), then splits the runs that missed
# the arrow (scripts/formation-unreached-3d.py):
#   long: the arrow's window lengthened by 60 s (line astern and flare ordered 60 s later, the
#         run 60 s longer), so that every run shows how long its arrow takes;
#   free: that, and no intruder (the paper's obstacle 5 km abeam, no generated ones): the time
#         the formation law needs with nothing to avoid.
# Usage: scripts/formation-unreached-3d.sh [RUNS (1000)] [OUT_DIR (build/unreached-3d)] [OVERRIDES]
# e.g. OVERRIDES='apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.turn: 1'
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000}
out=${2:-build/unreached-3d}
ov=${3:-}
wm=build/cli/wingman
root=$(pwd)
mkdir -p "$out"
c=configs/campaigns/apf-3d-moving-obstacle-10k.yaml
base=(-e "s|^runs: .*|runs: $runs|" -e "s|^scenario: \.\./|scenario: $root/configs/|")
[ -n "$ov" ] && base+=(-e "s|^overrides: {\(.*\)}|overrides: {\1, $ov}|")
long=(-e 's|\(path: "schedule\[2\].time_s", dist: normal, mean: \)70|\1130|'
  -e 's|\(path: "schedule\[3\].time_s", dist: normal, mean: \)90|\1150|'
  -e 's|^overrides: {|overrides: {duration_s: 210, "schedule[4].time_s": 160, |')
free=(-e 's|\(path: "world.obstacles\[0\].east_m", dist: normal, mean: \)70|\15070|'
  -e 's|^    count: \[0, 1\]|    count: [0, 0]|')
sed "${base[@]}" "$c" >"$out/base.yaml"
sed "${base[@]}" "${long[@]}" "$c" >"$out/long.yaml"
sed "${base[@]}" "${long[@]}" "${free[@]}" "$c" >"$out/free.yaml"
for k in base long free; do
  rm -f "$out/$k.db"
  nice -n 5 "$wm" mc "$out/$k.yaml" --out "$out/$k.db" --threads 2 --quiet >/dev/null
done
python3 scripts/formation-unreached-3d.py "$out/base.db" "$out/long.db" "$out/free.db"
