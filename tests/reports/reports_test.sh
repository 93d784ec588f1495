#!/usr/bin/env bash
# The report scripts end to end: a small campaign and its tuned twin, the comparison report
# (worst runs replayed and bit-checked), and the tuning plot. Usage: reports_test.sh WINGMAN SRC
set -euo pipefail
wm=$1
src=$2
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
fail() { echo "FAIL: $*"; exit 1; }

"$wm" mc "$src/tests/data/mc-campaign.yaml" --out "$tmp/a.db" --quiet >/dev/null
"$wm" tune "$src/tests/data/tune-job.yaml" --out "$tmp/tune" --quiet --max-evaluations 8 >/dev/null
"$wm" mc "$tmp/tune/tuned-campaign.yaml" --out "$tmp/b.db" --quiet >/dev/null
/usr/bin/python3 "$src/reports/campaign_report.py" "$tmp/a.db" "$tmp/report" --compare "$tmp/b.db" \
  --worst 1 --wingman "$wm" > "$tmp/report.out"
grep -q "0 differ" "$tmp/report.out" || fail "a replayed run differs: $(cat "$tmp/report.out")"
html=$tmp/report/report.html
for want in "every checksum matches" "mc-test vs mc-test-tuned" "min_separation_m p5" "bit-identical" "events.png" \
            "distributions.png" "rank correlations" "c1-run-" "<h2>Why: the events"; do
  grep -q -- "$want" "$html" || fail "report lacks '$want'"
done
for png in events distributions sensitivity-0 sensitivity-1; do
  test -s "$tmp/report/$png.png" || fail "no $png.png"
done
ls "$tmp/report"/c0-run-*.png >/dev/null || fail "no worst-run plot"
/usr/bin/python3 "$src/reports/plot_tuning.py" "$tmp/tune/tuning.json" "$tmp/tuning.png"
test -s "$tmp/tuning.png" || fail "no tuning plot"
# The why section of a campaign with events (separations below a 45 m threshold) beside one
# without: its breakdown, where the events are, their drivers and the worst event replayed.
sed -e "s#^scenario: .*#scenario: $src/tests/data/mc-scenario.yaml#" -e 's/^runs: 24/runs: 8/' \
  -e 's/^name: mc-test/name: mc-test-events/' \
  -e 's/^statistics: .*/statistics: {separation_threshold_m: 45}/' "$src/tests/data/mc-campaign.yaml" > "$tmp/events.yaml"
"$wm" mc "$tmp/events.yaml" --out "$tmp/e.db" --quiet >/dev/null
/usr/bin/python3 "$src/reports/campaign_report.py" "$tmp/e.db" "$tmp/ereport" --compare "$tmp/a.db" \
  --worst 0 --wingman "$wm" > "$tmp/ereport.out"
grep -Eq "\(([1-9]) runs replayed, 0 differ\)" "$tmp/ereport.out" || fail "the worst event's replay: $(cat "$tmp/ereport.out")"
for want in "<h3>separation_below_threshold</h3>" "pair=follower-follower" "<h4>Where</h4>" \
            "<h4>Drivers</h4>" "bit-identical" "c0-run-" "<h4>Against exposure</h4>" \
            "pair-seconds" "<td>link_dropped</td>"; do
  grep -q -- "$want" "$tmp/ereport/report.html" || fail "the events report lacks '$want'"
done
test -s "$tmp/ereport/why-where-separation_below_threshold.png" || fail "no why-where plot"
# A campaign whose runs all fail, and one whose runs fail at once: the report still renders.
sed -e "s#^scenario: .*#scenario: $src/tests/data/mc-scenario.yaml#" -e 's/^runs: 24/runs: 4/' \
  "$src/tests/data/mc-campaign.yaml" > "$tmp/failing.yaml"
echo "test_faults: {throw: [0, 1, 2, 3]}" >> "$tmp/failing.yaml"
"$wm" mc "$tmp/failing.yaml" --out "$tmp/f.db" --quiet >/dev/null || true
/usr/bin/python3 "$src/reports/campaign_report.py" "$tmp/f.db" "$tmp/freport" \
  --worst 1 --wingman "$wm" > "$tmp/freport.out" || fail "the report of a failing campaign: $(cat "$tmp/freport.out")"
grep -q "No run ended ok" "$tmp/freport/report.html" || fail "the failing campaign's report says nothing of it"
grep -q "No events in any run" "$tmp/freport/report.html" || fail "the failing campaign's why section"
# A store whose path holds URI characters opens as the file it names (not 'a', not 'aA').
mkdir -p "$tmp/odd #?%41"
cp "$tmp/a.db" "$tmp/odd #?%41/a#b?c%41.db"
/usr/bin/python3 "$src/reports/campaign_report.py" "$tmp/odd #?%41/a#b?c%41.db" "$tmp/oreport" \
  --worst 1 --wingman "$wm" > "$tmp/oreport.out" || fail "a store path with #?%: $(cat "$tmp/oreport.out")"
grep -q "mc-test" "$tmp/oreport/report.html" || fail "the odd-path report lacks its campaign"
# The Sobol section: a small design of the test campaign beside its store's rank correlations.
"$wm" sensitivity "$src/tests/data/mc-campaign.yaml" --metric min_separation_m --runs 8 \
  --out "$tmp/sens" --quiet >/dev/null
/usr/bin/python3 "$src/reports/campaign_report.py" "$tmp/a.db" "$tmp/sreport" --worst 0 \
  --sensitivity "$tmp/sens" --wingman "$wm" > "$tmp/sreport.out" || fail "the Sobol section: $(cat "$tmp/sreport.out")"
grep -q "<h2>Sobol sensitivity" "$tmp/sreport/report.html" || fail "the report lacks the Sobol section"
test -s "$tmp/sreport/sobol.png" || fail "no sobol.png"
echo "reports: ok"
