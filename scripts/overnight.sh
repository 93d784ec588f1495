#!/usr/bin/env bash
# The overnight jobs: every shipped tuning job in full (no evaluation or run cap), each
# resumed from its journal if it was stopped, certified on its fresh runs, with a report
# comparing the campaign's default gains with the certification. Output goes to
# out/overnight/ (or the directory in $1); JOBS="apf-2d-gains pid-formation-gains" chooses
# some of configs/tuning/. Each job prints one progress line an evaluation.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-out/overnight}
bash scripts/install-deps.sh
bash scripts/build.sh
mkdir -p "$out"
wm=./build/cli/wingman
jobs=${JOBS:-$(ls configs/tuning/ | sed 's/\.yaml$//')}
for job in $jobs; do
  file=configs/tuning/$job.yaml
  campaign=$(sed -n 's/^campaign: *//p' "$file")
  campaign=$(cd configs/tuning && realpath "$campaign")
  name=$(basename "$campaign" .yaml)
  echo "== $job (campaign $name)"
  rc=0
  $wm mc "$campaign" --out "$out/$name.db" --gate || rc=$?
  [ "$rc" -le 1 ] || exit "$rc"
  rc=0
  $wm tune "$file" --out "$out/$job" || rc=$?
  [ "$rc" -le 1 ] || exit "$rc"
  if [ -f "$out/$job/certification.db" ]; then
    /usr/bin/python3 reports/campaign_report.py "$out/$name.db" "$out/$job/report" \
      --compare "$out/$job/certification.db"
  fi
done
