#!/usr/bin/env bash
# Flies RUNS-run probes of the 2D and 3D campaigns with each APF law variant on (a campaign
# override, docs/MODEL.md "Law variants") against the default on the same runs (same
# campaign, seed and draws), then tabulates `wingman stats --json` of every store.
# Usage: scripts/law-variant-probes.sh [RUNS (1000)] [OUT_DIR (build/variant-probes)] [THREADS (2)]
# CAMPAIGNS="..." and VARIANTS="name ..." restrict the set (default: all of both campaigns).
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000}
out=${2:-build/variant-probes}
threads=${3:-2}
wm=build/cli/wingman
root=$(pwd)
mkdir -p "$out"
variants=(
  "default|"
  "no_latency_reference|"
  "latency_compensation|apf.latency_compensation: 1"
  "latency_compensation+turn|apf.latency_compensation: 1, apf.latency_compensation_turn: 1"
  "slot_assignment|apf.slot_assignment: 1"
  "time_to_contact|apf.time_to_contact_s: 10"
  "avoidance_cap_x3|apf.velocity.avoidance_cap_scale: 3"
  "ttc+cap_x3|apf.time_to_contact_s: 10, apf.velocity.avoidance_cap_scale: 3"
  "cap_x3_obstacles|apf.velocity.avoidance_cap_scale: 3, apf.velocity.avoidance_cap_aircraft: 0"
  "ttc+cap_x3_obstacles|apf.time_to_contact_s: 10, apf.velocity.avoidance_cap_scale: 3, apf.velocity.avoidance_cap_aircraft: 0"
  "all|apf.latency_compensation: 1, apf.latency_compensation_turn: 1, apf.slot_assignment: 1, apf.time_to_contact_s: 10, apf.velocity.avoidance_cap_scale: 3"
  "predictive|apf.predictive_avoidance.horizon_s: 8"
  "predictive+aircraft|apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.aircraft: 1"
  "predictive+aircraft_b20_x2|apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.aircraft: 1, apf.predictive_avoidance.buffer_m: 20, apf.predictive_avoidance.cap_scale: 2"
  "predictive+aircraft_b30_x3|apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.aircraft: 1, apf.predictive_avoidance.buffer_m: 30, apf.predictive_avoidance.cap_scale: 3"
  "predictive+aircraft_b30_x3_turn|apf.predictive_avoidance.horizon_s: 8, apf.predictive_avoidance.aircraft: 1, apf.predictive_avoidance.buffer_m: 30, apf.predictive_avoidance.cap_scale: 3, apf.predictive_avoidance.turn: 1"
)
for c in ${CAMPAIGNS:-apf-2d-nofly-10k apf-3d-moving-obstacle-10k}; do
  for v in "${variants[@]}"; do
    name=${v%%|*}
    ov=${v#*|}
    if [ -n "${VARIANTS:-}" ] && [[ " $VARIANTS " != *" $name "* ]]; then continue; fi
    f="$out/$c--$name.yaml"
    # The shipped campaign, cut to RUNS runs, its scenario path made absolute, plus the override.
    # no_latency_reference: the same campaign with its link latency removed (2D only: the 3D
    # campaign has none), what latency compensation would ideally recover.
    latency=()
    if [ "$name" = no_latency_reference ]; then
      grep -q '^  latency_s:' "configs/campaigns/$c.yaml" || continue
      latency=(-e "s|^  latency_s: .*|  latency_s: 0|")
    fi
    sed -e "s|^runs: .*|runs: $runs|" -e "s|^scenario: \.\./|scenario: $root/configs/|" \
      "${latency[@]}" "configs/campaigns/$c.yaml" >"$f"
    # A campaign with overrides of its own (the 3D one's) keeps them, the probe's after.
    if [ -n "$ov" ]; then
      if grep -q '^overrides: {' "$f"; then
        sed -i "s|^overrides: {\(.*\)}|overrides: {\1, $ov}|" "$f"
      else
        echo "overrides: {$ov}" >>"$f"
      fi
    fi
    rm -f "$out/$c--$name.db"
    start=$(date +%s)
    nice -n 5 "$wm" mc "$f" --out "$out/$c--$name.db" --threads "$threads" --quiet
    echo "$c $name: $(($(date +%s) - start)) s" >&2
    "$wm" stats "$out/$c--$name.db" --json >"$out/$c--$name.json"
  done
done
python3 scripts/law-variant-table.py "$out"/*.json
