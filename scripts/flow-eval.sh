#!/usr/bin/env bash
# Evaluates a flow model against `geometric` (and the `geometric+flow` hybrid) on the validation
# suites, and — with ZERO_SHOT=1, once per finished model — on zero-shot-20: every row with the
# paired, scene-level bootstrap 95 % interval of its difference to `geometric` (`posebench compare`).
#   scripts/flow-eval.sh [MODEL_DIR]     # default: the committed model
# Writes runs/flow-eval/<suite>-<predictor>/ and prints the table of reports/flow.md.
set -euo pipefail
cd "$(dirname "$0")/.."
BIN=${BIN:-./target/release/posebench}
OUT=${OUT:-runs/flow-eval}
MODEL=${1:-}
SUITES=${SUITES:-"flow-validation train-validation"}
[ "${ZERO_SHOT:-0}" = 1 ] && SUITES="$SUITES zero-shot-20"
mkdir -p "$OUT"
for suite in $SUITES; do
  for p in geometric flow geometric+flow; do
    dir="$OUT/$suite-$p"
    [ -f "$dir/metrics.json" ] && [ "${SKIP_EXISTING:-1}" = 1 ] && continue
    args=(run "suites/$suite.toml" --predictor "$p" --out "$dir")
    if [ "$p" = flow ] && [ -n "$MODEL" ]; then args+=(--flow-model "$MODEL"); fi
    rm -rf "$dir"
    "$BIN" "${args[@]}" > "$OUT/$suite-$p.log" 2>&1 || true
  done
  for p in flow geometric+flow; do
    "$BIN" compare "$OUT/$suite-geometric" "$OUT/$suite-$p" --json > "$OUT/$suite-$p-vs-geometric.json" 2>/dev/null || true
  done
done
python3 - "$OUT" $SUITES <<'PY'
import sys
sys.path.insert(0, "scripts")
from flow_report import NET_HEADER, net_cells, paired_deltas, summary
out, suites = sys.argv[1], sys.argv[2:]
print(f"| suite | predictor | {NET_HEADER} | Δ VUS@5°5cm vs geometric | Δ Deg vs geometric |")
print("|:--|:--|" + "--:|" * 8)
for suite in suites:
    for p in ["geometric", "flow", "geometric+flow"]:
        s = summary(f"{out}/{suite}-{p}")
        if s is None:
            print(f"| {suite} | {p} | (no run: see {out}/{suite}-{p}.log) |")
            continue
        deltas = ["", ""] if p == "geometric" else paired_deltas(f"{out}/{suite}-{p}-vs-geometric.json")
        print(f"| {suite} | {p} | " + " | ".join(net_cells(s) + deltas) + " |")
PY
