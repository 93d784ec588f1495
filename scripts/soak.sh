#!/usr/bin/env bash
# The soak (docs/RELIABILITY.md, "Soak"): the 2D campaign with `runs:` raised (1,000,000 by
# default), flown once into DIR/soak.db with its resident memory sampled every 10 s, killed
# (SIGKILL) half way and resumed with the same command; then the times of `stats`, `verify`
# and the report on the finished store. About 50 min on 2 free cores for a million runs.
#   bash scripts/soak.sh [RUNS] [DIR]        default 1000000, out/soak
# Writes DIR/memory.tsv (elapsed s, phase, VmRSS kB, store bytes, stored runs) and
# DIR/summary.txt; prints progress as it goes.
set -euo pipefail
cd "$(dirname "$0")/.."
runs=${1:-1000000}
dir=${2:-out/soak}
bin=${WINGMAN_BIN:-build/cli/wingman}
[ -x "$bin" ] || bash scripts/build.sh
mkdir -p "$dir"
campaign=$dir/apf-2d-nofly-soak.yaml
# The shipped campaign with its run count and name changed, its scenario path made absolute.
sed -e "s/^runs: .*/runs: $runs/" -e "s/^name: .*/name: apf-2d-nofly-soak-$runs/" \
  -e "s|^scenario: \.\./|scenario: $PWD/configs/|" configs/campaigns/apf-2d-nofly-10k.yaml >"$campaign"
store=$dir/soak.db
log=$dir/mc.log
mem=$dir/memory.tsv
summary=$dir/summary.txt
[ -f "$mem" ] || printf 'elapsed_s\tphase\trss_kb\tstore_bytes\tstored_runs\n' >"$mem"
t0=$(date +%s)

stored() { grep -o '\[mc\] [0-9]*' "$log" 2>/dev/null | tail -1 | grep -o '[0-9]*$' || echo 0; }
bytes() { du -cb "$store" "$store"-wal 2>/dev/null | tail -1 | cut -f1; }

# Flies (or resumes) the campaign, sampling its memory; with a kill point, SIGKILLs it once
# the progress line passes that many runs.
fly() {
  local phase=$1 kill_at=${2:-0}
  : >"$log"
  "$bin" mc "$campaign" --out "$store" --threads 2 >>"$dir/mc.out" 2>"$log" &
  local pid=$!
  local last=0
  while kill -0 "$pid" 2>/dev/null; do
    sleep 10
    local rss
    rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || echo 0)
    local now=$(($(date +%s) - t0)) n
    n=$(stored)
    printf '%s\t%s\t%s\t%s\t%s\n' "$now" "$phase" "${rss:-0}" "$(bytes)" "$n" >>"$mem"
    if [ $((now - last)) -ge 60 ]; then
      echo "soak: $phase, ${now} s: $(tail -c 200 "$log" | tr '\r' '\n' | grep '\[mc\]' | tail -1)"
      last=$now
    fi
    if [ "$kill_at" -gt 0 ] && [ "$n" -ge "$kill_at" ]; then
      kill -9 "$pid"
      wait "$pid" 2>/dev/null || true
      echo "soak: SIGKILL at ${now} s after the progress line showed $n runs"
      echo "killed at ${now} s with the progress line at $n runs (this process)" >>"$summary"
      return
    fi
  done
  wait "$pid"
}

: >"$summary"
if [ ! -f "$store" ]; then
  fly first $((runs / 2))
fi
fly resume
echo "flown in $(($(date +%s) - t0)) s (start to finish, the kill and resume included)" >>"$summary"
tail -3 "$dir/mc.out" >>"$summary"
peak=$(awk -F'\t' 'NR > 1 && $3 > m {m = $3} END {print m}' "$mem")
echo "peak VmRSS ${peak} kB; store $(bytes) bytes" >>"$summary"
timed() {
  local what=$1
  shift
  local s
  s=$(date +%s%N)
  /usr/bin/time -f "%M kB max RSS" -o "$dir/time.tmp" "$@" >"$dir/$what.out" 2>&1 || echo "$what exited $?" >>"$summary"
  echo "$what: $((($(date +%s%N) - s) / 1000000)) ms, $(cat "$dir/time.tmp")" >>"$summary"
  echo "soak: $what done"
}
timed stats "$bin" stats "$store"
timed verify "$bin" verify "$store"
timed report /usr/bin/python3 reports/campaign_report.py "$store" "$dir/report"
cat "$summary"
