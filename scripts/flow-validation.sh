#!/usr/bin/env bash
# How the committed flow model's inference settings were chosen, and what they give. Writes
# reports/flow-validation.md:
#   1. suites/train-validation.toml (train-split categories, unseen scenes) with the committed model:
#      the network's own labelling vs the fallback, the relabelling rules, and the box sources;
#   2. suites/holdout-validation.toml and suites/holdout-b-validation.toml (three train categories
#      each, unseen by the models of configs/flow-holdout.toml and configs/flow-holdout-b.toml): the
#      same settings for categories the network has not seen — the setting the zero-shot suite is in;
#   3. suites/zero-shot-20.toml, run once per setting only to report it (nothing is chosen there);
#   4. suites/holdout-validation-2.toml and suites/holdout-b-validation-2.toml (the same held-out
#      categories, another seed, twice the scenes), the relabelling settings only: they break exact
#      ties of the rule and replicate it on fresh scenes.
#
#   scripts/flow-validation.sh                       # trains the holdout models if they are missing
#   HOLDOUT=runs/flow-holdout HOLDOUT_B=runs/flow-holdout-b BIN=target/release/posebench scripts/flow-validation.sh
#   REPORT_ONLY=1 BIN=target/release/posebench scripts/flow-validation.sh   # tables only
#   MODEL=runs/flow-train OUT=runs/flow-validation-new scripts/flow-validation.sh   # a retrained model
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/flow-validation}
HOLDOUT=${HOLDOUT:-runs/flow-holdout}
HOLDOUT_B=${HOLDOUT_B:-runs/flow-holdout-b}
# MODEL: the model of train-validation and zero-shot-20 (a trained folder; default the committed one).
MODEL=${MODEL:-committed}
REPORT=${REPORT:-reports/flow-validation.md}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"
# The committed inference settings (predictor/weights/flow.json), passed explicitly so that the
# holdout models run with them too.
mapfile -t COMMITTED < <(python3 scripts/flow_report.py)
# REPORT_ONLY=1: rewrite the tables from the runs already in $OUT.
if [ -z "${REPORT_ONLY:-}" ]; then
if [ ! -f "$HOLDOUT/flow.safetensors" ]; then
    "$BIN" train configs/flow-holdout.toml --out "$HOLDOUT" > "$OUT/holdout.train.log" 2>&1
fi
if [ ! -f "$HOLDOUT_B/flow.safetensors" ]; then
    "$BIN" train configs/flow-holdout-b.toml --out "$HOLDOUT_B" > "$OUT/holdout-b.train.log" 2>&1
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

for suite in train-validation holdout-validation holdout-b-validation zero-shot-20 \
    holdout-validation-2 holdout-b-validation-2; do
    model=$MODEL
    case $suite in
        holdout-validation*) model=$HOLDOUT ;;
        holdout-b-validation*) model=$HOLDOUT_B ;;
    esac
    run "$suite-geometric" "$suite" geometric
    run "$suite-default" "$suite" "$model" "${COMMITTED[@]}"
    for c in 0 0.25 0.375 0.5 0.625 0.75 1.0; do
        run "$suite-conf$c" "$suite" "$model" relabel=any "min_confidence=$c"
    done
    for k in 0 1.0 1.25; do
        for c in 0 0.5 0.75; do
            run "$suite-up-k$k-c$c" "$suite" "$model" relabel=up_axis "tip_ratio=$k" "min_confidence=$c"
        done
    done
    # The second draws only break ties and replicate the relabelling settings.
    case $suite in *-2) continue ;; esac
    run "$suite-raw" "$suite" "$model" refine=none box=learned min_confidence=0
    run "$suite-completed" "$suite" "$model" box=completed relabel=any min_confidence=0
    run "$suite-learnedbox" "$suite" "$model" box=learned relabel=any min_confidence=0
    run "$suite-centre" "$suite" "$model" box=centre "${COMMITTED[@]}"
done
fi

python3 - "$OUT" "$HOLDOUT" "$HOLDOUT_B" "${COMMITTED[*]}" "$MODEL" > "$REPORT" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts")
import flow_report
out, holdout, holdout_b, committed, model = sys.argv[1:6]
model = "the committed model" if model == "committed" else f"the model in `{model}`"
rows = [
    ("geometric (training-free baseline)", "geometric"),
    (f"flow, committed settings (snap, fitted box, {committed})", "default"),
]
rows += [(f"flow, relabel any, min_confidence {c}" + (" (the network's own labelling)" if c == "0" else ""),
          f"conf{c}") for c in ["0", "0.25", "0.375", "0.5", "0.625", "0.75", "1.0"]]
rows += [(f"flow, relabel up_axis, tip_ratio {k}, min_confidence {c}", f"up-k{k}-c{c}")
         for k in ["0", "1.0", "1.25"] for c in ["0", "0.5", "0.75"]]
rows += [
    ("flow, raw network output (refine none, learned box)", "raw"),
    ("flow, box completed (learned extents grow the fit), relabel any, no fallback", "completed"),
    ("flow, box learned (snapped rotation), relabel any, no fallback", "learnedbox"),
    ("flow, box centre (learned centre, fitted extents), committed relabelling", "centre"),
]
suites = [("train-validation", "train-split categories, unseen scenes"),
          ("holdout-validation", "ketchup_bottle, tissue_box, frying_pan: unseen by the holdout model"),
          ("holdout-b-validation", "egg_carton, book, salt_shaker: unseen by the holdout-b model"),
          ("zero-shot-20", "the benchmark (reported, not tuned on)"),
          ("holdout-validation-2", "second draw of holdout-validation (seed 101, 24 scenes; tie-break)"),
          ("holdout-b-validation-2", "second draw of holdout-b-validation (seed 101, 24 scenes; tie-break)")]
print("# How the flow model's inference settings were chosen\n")
print("Produced by `scripts/flow-validation.sh`. Settings are chosen on the validation suites, never on "
      "zero-shot-20, which is shown last only to report it. `train-validation` and `zero-shot-20` use "
      f"{model}; the two holdout suites use the models of `configs/flow-holdout.toml` "
      f"(`{holdout}`) and `configs/flow-holdout-b.toml` (`{holdout_b}`): the committed recipe without "
      "their suite's three categories, so that those are unseen, as the zero-shot ones are.\n")


def summary(suite, name):
    p = os.path.join(out, f"{suite}-{name}", "metrics.json")
    return json.load(open(p))["summary"] if os.path.exists(p) else None


# The rule, fixed before the holdout-b model existed: the highest mean VUS@5°5cm over the two holdout
# suites (unseen categories, what zero-shot is); within 0.1 of it, the highest train-validation
# VUS@5°5cm, then the highest mean holdout AUC@50. Only settings that keep the fitted box compete.
cands = [(label, name) for label, name in rows if name.startswith(("conf", "up-"))]
scored = []
for label, name in cands:
    s = [summary(x, name) for x in ("holdout-validation", "holdout-b-validation", "train-validation")]
    if None in s:
        continue
    scored.append((label, (s[0]["VUS_5d5cm"] + s[1]["VUS_5d5cm"]) * 50, s[2]["VUS_5d5cm"] * 100,
                   (s[0]["AUC_IoU50"] + s[1]["AUC_IoU50"]) * 50))
def second_draw(name):
    s = [summary(x, name) for x in ("holdout-validation-2", "holdout-b-validation-2")]
    return None if None in s else (s[0]["VUS_5d5cm"] + s[1]["VUS_5d5cm"]) * 50


if scored:
    top = max(v for _, v, _, _ in scored)
    best = max((x for x in scored if x[1] >= top - 0.1), key=lambda x: (x[2], x[3]))
    # An exact tie on all three (settings that change no object of the first draws differently) is
    # broken by the mean VUS@5°5cm over the second draws of the holdout suites (seed 101, twice the
    # scenes); still tied, the first listed.
    tied = [x for x in scored if x[1:] == best[1:]]
    names = dict(cands)
    if len(tied) > 1:
        draws = [(second_draw(names[x[0]]), i, x) for i, x in enumerate(tied)]
        if all(d is not None for d, _, _ in draws):
            best = max(draws, key=lambda d: (d[0], -d[1]))[2]
    print("## The choice\n")
    print("Rule: the highest mean VUS@5°5cm over the two holdout suites; among settings within 0.1 of it, "
          "the highest train-validation VUS@5°5cm, then the highest mean holdout AUC@50; settings tied "
          "exactly on all three, by the mean VUS@5°5cm over the second draws of the holdout suites "
          "(`suites/holdout-validation-2.toml`, `suites/holdout-b-validation-2.toml`: seed 101, 24 "
          "scenes each), then the first listed. The last column replicates the first on those draws.\n")
    print("| setting | holdout mean VUS@5°5cm | train-validation VUS@5°5cm | holdout mean AUC@50 "
          "| second draws: holdout mean VUS@5°5cm |\n|:--|--:|--:|--:|--:|")
    for label, a, b, c in sorted(scored, key=lambda x: -x[1]):
        mark = " **(chosen)**" if label == best[0] else ""
        d = second_draw(names[label])
        print(f"| {label}{mark} | {a:.2f} | {b:.2f} | {c:.2f} | " + ("—" if d is None else f"{d:.2f}") + " |")
    if len(tied) > 1:
        print(f"\n{len(tied)} settings tied exactly on the three first-draw criteria: "
              + ", ".join(f"`{x[0]}`" for x in tied) + "; the second draws decided.")
    print()
for suite, what in suites:
    print(f"## {suite} — {what}\n")
    print(flow_report.header("setting", ["n"]))
    for label, name in rows:
        if suite.endswith("-2") and not os.path.exists(os.path.join(out, f"{suite}-{name}")):
            continue
        print(flow_report.row(label, os.path.join(out, f"{suite}-{name}"), f"{out}/{suite}-{name}.log",
                              lambda s: [s["n_objects"]]))
    print()
PY
echo "wrote $REPORT"
