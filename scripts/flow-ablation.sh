#!/usr/bin/env bash
# The flow model's ablations (the paper's "Ablation Study" columns), each trained the same way from
# configs/geometric-flow.toml (the geometric+flow hybrid) with one setting changed, then run on suites/zero-shot-20.toml with the network's
# own choices (`min_confidence=0`: no fallback to the fit's labelling, which would hide the
# differences); plus the Heun-step ablation (1/3/5/10 steps) and the inference settings (refine, box,
# the fallback) on the reference model. Writes reports/flow-ablation.md.
#
#   scripts/flow-ablation.sh                # STEPS=1500 training steps per variant (about 3 min each)
#   STEPS=3000 OUT=runs/abl scripts/flow-ablation.sh
#   BIN=/path/to/posebench scripts/flow-ablation.sh   # a given binary, no build
#   REPORT_ONLY=1 BIN=target/release/posebench scripts/flow-ablation.sh   # the table only
#   TRAIN_ONLY_MISSING=1 scripts/flow-ablation.sh   # reuse the variants already trained in $OUT
#   BASE=reports/archive/configs/flow-v3.toml scripts/flow-ablation.sh   # another recipe (the committed table's)
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-1500}
OUT=${OUT:-runs/flow-ablation}
# The recipe every variant changes one setting of.
BASE=${BASE:-configs/geometric-flow.toml}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"
# REPORT_ONLY=1: rewrite the table from the runs already in $OUT.
if [ -z "${REPORT_ONLY:-}" ]; then

variant() { # name key value; TRAIN_ONLY_MISSING=1 keeps a variant already trained in $OUT
    local name=$1 key=$2 value=$3
    if [ -n "${TRAIN_ONLY_MISSING:-}" ] && [ -f "$OUT/$name/flow.safetensors" ]; then
        return
    fi
    sed -E "s/^$key = .*/$key = \"$value\"/" "$BASE" > "$OUT/$name.toml"
    "$BIN" train "$OUT/$name.toml" --steps "$STEPS" --out "$OUT/$name" > "$OUT/$name.train.log" 2>&1
}

variant film fusion film
variant concat fusion concat
variant geometry_only fusion geometry_only
variant semantic_only fusion semantic_only
variant regression6d rotation regression6d
variant paper_path path paper
variant frame_gravity frame gravity

run() { # name extra-args...
    local name=$1
    shift
    "$BIN" run suites/zero-shot-20.toml --predictor geometric+flow "$@" --out "$OUT/run-$name" > "$OUT/run-$name.log" 2>&1 || true
}
OWN=(--flow-set relabel=any --flow-set min_confidence=0)
# The committed inference settings (predictor/weights/geometric-flow.json), for the second table.
COMMITTED=()
while read -r kv; do COMMITTED+=(--flow-set "$kv"); done < <(python3 scripts/flow_report.py)
for v in film concat geometry_only semantic_only regression6d paper_path frame_gravity; do
    run "$v" --flow-model "$OUT/$v" "${OWN[@]}"
done
for v in film concat geometry_only semantic_only regression6d paper_path frame_gravity; do
    run "$v-committed" --flow-model "$OUT/$v" "${COMMITTED[@]}"
done
for n in 1 3 10; do
    run "film-steps$n" --flow-model "$OUT/film" --flow-steps "$n" "${OWN[@]}"
done
run film-gated --flow-model "$OUT/film" --flow-set relabel=any --flow-set min_confidence=0.625
run film-norefine --flow-model "$OUT/film" "${OWN[@]}" --flow-set refine=none --flow-set box=learned
run film-completed --flow-model "$OUT/film" "${OWN[@]}" --flow-set box=completed
run film-learnedbox --flow-model "$OUT/film" "${OWN[@]}" --flow-set box=learned
"$BIN" run suites/zero-shot-20.toml --predictor geometric --out "$OUT/run-geometric" > "$OUT/run-geometric.log" 2>&1 || true
fi

python3 - "$OUT" "$STEPS" "$BASE" > reports/flow-ablation.md <<'PY'
import json, sys, os
sys.path.insert(0, "scripts")
import flow_report
out, steps, base = sys.argv[1], sys.argv[2], sys.argv[3]
rows = [
    ("geometric (training-free baseline)", "geometric"),
    ("flow · FiLM · geodesic · 5 steps · fitted frame, snapped, fitted box (reference)", "film"),
    ("reference with the flow-v2 fallback (relabel any, min_confidence = 0.625)", "film-gated"),
    ("fusion = concat", "concat"),
    ("fusion = geometry_only (PointNet++ only)", "geometry_only"),
    ("fusion = semantic_only (semantics only)", "semantic_only"),
    ("rotation = regression6d", "regression6d"),
    ("path = paper (literal piecewise targets)", "paper_path"),
    ("frame = gravity (the v1 recipe: no fitted frame, no snap, learned box)", "frame_gravity"),
    ("refine = none, box = learned (the network's raw output)", "film-norefine"),
    ("box = completed (learned extents grow the fitted box)", "film-completed"),
    ("box = learned (snapped rotation, learned box)", "film-learnedbox"),
    ("steps = 1", "film-steps1"),
    ("steps = 3", "film-steps3"),
    ("steps = 5", "film"),
    ("steps = 10", "film-steps10"),
]
trained_with = ", ".join(f"{k} {v}" for k, v in flow_report.relabel_settings(os.path.join(out, "film", "flow.json"))
                         if k != "tip_ratio")
print("# Flow model ablations on zero-shot-20\n")
print(f"Each variant trained by `posebench train` from `{base}` with one setting changed, "
      f"{steps} steps (same data, seed and schedule), then `posebench run suites/zero-shot-20.toml "
      f"--predictor geometric+flow --flow-model DIR --flow-set relabel=any --flow-set min_confidence=0` (the network's own choices; "
      f"one row keeps the flow-v2 fallback). The validation error is `posebench train`'s, measured "
      f"with the inference settings of `{base}` when the variant was trained ({trained_with}; "
      f"a regressor's confidence is always 1, so its error is the network's own). Produced by "
      f"`scripts/flow-ablation.sh` (STEPS={steps}).\n")
print(flow_report.header("configuration", ["Time (ms)", "val. rot. err (°)"]))
def extra(name):
    def cells(s):
        tj = os.path.join(out, name.split("-")[0], "flow.json")
        val = f"{json.load(open(tj))['validation_rot_err_deg']:.1f}" if os.path.exists(tj) and name != "geometric" else "—"
        return [f"{s['time_ms_per_object']:.2f}", val]
    return cells
for label, name in rows:
    print(flow_report.row(label, os.path.join(out, f"run-{name}"), f"{out}/run-{name}.log", extra(name)))
settings = ", ".join(f"{k} = {v}" for k, v in flow_report.relabel_settings())
print(f"\n## The same models with the committed inference settings ({settings})\n")
print("What each architecture gives as the benchmark runs it: the network decides only what the "
      "committed relabelling rule lets it decide (`--flow-set` of those three fields).\n")
print(flow_report.header("configuration", ["Time (ms)"]))
print(flow_report.row("geometric (training-free baseline)", os.path.join(out, "run-geometric"),
                      f"{out}/run-geometric.log", lambda s: [f"{s['time_ms_per_object']:.2f}"]))
trained = ["film", "concat", "geometry_only", "semantic_only", "regression6d", "paper_path", "frame_gravity"]
for name in trained:
    label = next(label for label, n in rows if n == name)
    run = f"run-{name}-committed"
    print(flow_report.row(label.replace(" (reference)", ""), os.path.join(out, run), f"{out}/{run}.log",
                          lambda s: [f"{s['time_ms_per_object']:.2f}"]))
PY
echo "wrote reports/flow-ablation.md"
