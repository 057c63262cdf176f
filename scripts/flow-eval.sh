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
import json, sys
out, suites = sys.argv[1], sys.argv[2:]
keys = [("AUC_IoU50", "AUC@50", 100), ("VUS_5d2cm", "VUS@5°2cm", 100), ("VUS_5d5cm", "VUS@5°5cm", 100),
        ("deg_mean", "Deg", 1), ("sht_mean", "Sht (cm)", 1)]
print("| suite | predictor | " + " | ".join(k[1] for k in keys) + " | n | Δ VUS@5°5cm vs geometric | Δ Deg vs geometric |")
print("|:--|:--|" + "--:|" * (len(keys) + 3))
for suite in suites:
    for p in ["geometric", "flow", "geometric+flow"]:
        try:
            s = json.load(open(f"{out}/{suite}-{p}/metrics.json"))["summary"]
        except FileNotFoundError:
            print(f"| {suite} | {p} | (no run: see {out}/{suite}-{p}.log) |")
            continue
        cells = [f"{s[k] * f:.2f}" for k, _, f in keys]
        deltas = ["", ""]
        if p != "geometric":
            try:
                c = json.load(open(f"{out}/{suite}-{p}-vs-geometric.json"))
                rows = {r["key"]: r for r in c["deltas"]}
                assert c["pairing"]["paired"], c["pairing"]
                for i, (k, f) in enumerate([("VUS_5d5cm", 100), ("deg_mean", 1)]):
                    r = rows["summary." + k]
                    lo, hi = r["interval_95"]
                    deltas[i] = f"{r['delta'] * f:+.2f} [{lo * f:+.2f}, {hi * f:+.2f}]"
            except (FileNotFoundError, KeyError, ValueError, AssertionError) as e:
                deltas = [f"(compare: {e})", ""]
        print(f"| {suite} | {p} | " + " | ".join(cells) + f" | {s['n_objects']} | " + " | ".join(deltas) + " |")
PY
