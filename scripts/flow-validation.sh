#!/usr/bin/env bash
# How the committed flow model's inference settings were chosen, and what they give. Writes
# reports/flow-validation.md:
#   1. suites/train-validation.toml (train-split categories, unseen scenes) with the committed model:
#      the network's own labelling vs the fallback, and the box sources;
#   2. suites/holdout-validation.toml (three train categories no training saw) with the model of
#      configs/flow-holdout.toml: the fallback threshold min_confidence and the box sources for
#      categories the network has not seen — the setting the zero-shot suite is in;
#   3. suites/zero-shot-20.toml, run once per setting only to report it (nothing is chosen there).
#
#   scripts/flow-validation.sh                       # trains runs/flow-holdout if it is missing
#   HOLDOUT=runs/flow-holdout BIN=target/release/posebench scripts/flow-validation.sh
#   REPORT_ONLY=1 BIN=target/release/posebench scripts/flow-validation.sh   # tables only
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/flow-validation}
HOLDOUT=${HOLDOUT:-runs/flow-holdout}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"
# REPORT_ONLY=1: rewrite the tables from the runs already in $OUT.
if [ -z "${REPORT_ONLY:-}" ]; then
if [ ! -f "$HOLDOUT/flow.safetensors" ]; then
    "$BIN" train configs/flow-holdout.toml --out "$HOLDOUT" > "$OUT/holdout.train.log" 2>&1
fi

run() { # name suite model(committed|dir) flow-set...
    local name=$1 suite=$2 model=$3
    shift 3
    local args=(run "suites/$suite.toml" --out "$OUT/$name")
    if [ "$model" = geometric ]; then
        args+=(--predictor geometric)
    else
        args+=(--predictor flow)
        [ "$model" = committed ] || args+=(--flow-model "$model")
        for kv in "$@"; do args+=(--flow-set "$kv"); done
    fi
    "$BIN" "${args[@]}" > "$OUT/$name.log" 2>&1 || true
}

for suite in train-validation holdout-validation zero-shot-20; do
    model=committed
    [ "$suite" = holdout-validation ] && model=$HOLDOUT
    run "$suite-geometric" "$suite" geometric
    run "$suite-default" "$suite" "$model" min_confidence=0.625
    for c in 0 0.25 0.375 0.5 0.75 1.0; do
        run "$suite-conf$c" "$suite" "$model" "min_confidence=$c"
    done
    run "$suite-raw" "$suite" "$model" refine=none box=learned min_confidence=0
    run "$suite-completed" "$suite" "$model" box=completed min_confidence=0
    run "$suite-learnedbox" "$suite" "$model" box=learned min_confidence=0
    run "$suite-completed-gated" "$suite" "$model" box=completed min_confidence=0.625
done
fi

python3 - "$OUT" "$HOLDOUT" > reports/flow-validation.md <<'PY'
import os, sys
sys.path.insert(0, "scripts")
import flow_report
out, holdout = sys.argv[1], sys.argv[2]
rows = [
    ("geometric (training-free baseline)", "geometric"),
    ("flow, committed settings (snap, fitted box, min_confidence 0.625)", "default"),
    ("flow, min_confidence 0 (the network's own labelling)", "conf0"),
    ("flow, min_confidence 0.25", "conf0.25"),
    ("flow, min_confidence 0.375", "conf0.375"),
    ("flow, min_confidence 0.5", "conf0.5"),
    ("flow, min_confidence 0.75", "conf0.75"),
    ("flow, min_confidence 1.0 (only unanimous hypotheses relabel)", "conf1.0"),
    ("flow, raw network output (refine none, learned box)", "raw"),
    ("flow, box completed (learned extents grow the fit), no fallback", "completed"),
    ("flow, box learned (snapped rotation), no fallback", "learnedbox"),
    ("flow, box completed, committed fallback", "completed-gated"),
]
print("# How the flow model's inference settings were chosen\n")
print("Produced by `scripts/flow-validation.sh`. Settings are chosen on the two validation suites, never on "
      "zero-shot-20, which is shown last only to report it. `train-validation` and `zero-shot-20` use the "
      "committed model; `holdout-validation` uses the model of `configs/flow-holdout.toml` "
      f"(`{holdout}`: the committed recipe without ketchup_bottle, tissue_box and frying_pan), so that its "
      "three categories are unseen, as the zero-shot ones are.\n")
for suite, what in [("train-validation", "train-split categories, unseen scenes"),
                    ("holdout-validation", "categories the network never saw (category-level validation)"),
                    ("zero-shot-20", "the benchmark (reported, not tuned on)")]:
    print(f"## {suite} — {what}\n")
    print(flow_report.header("setting", ["n"]))
    for label, name in rows:
        print(flow_report.row(label, os.path.join(out, f"{suite}-{name}"), f"{out}/{suite}-{name}.log",
                              lambda s: [s["n_objects"]]))
    print()
PY
echo "wrote reports/flow-validation.md"
