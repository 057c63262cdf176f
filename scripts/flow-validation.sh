#!/usr/bin/env bash
# How the committed flow model's inference settings were chosen, and what they give. Writes
# reports/flow-validation.md:
#   1. suites/train-validation.toml (train-split categories, unseen scenes) with the committed model:
#      the network's own labelling vs the fallback, the relabelling rules, and the box sources;
#   2. four-fold category-level validation: the twelve train categories in four folds of three, each
#      left out of one model's data (configs/flow-holdout.toml, flow-holdout-b.toml, flow-holdout-c.toml,
#      flow-holdout-d.toml), each fold's categories on two draws of scenes no training run uses
#      (suites/holdout{,-b,-c,-d}-validation.toml, seed 99, 12 scenes; the -2 suites, seed 101, 24
#      scenes): the same settings for categories the network has not seen, the setting the zero-shot
#      suite is in. The rule (in the report) chooses on these eight suites;
#   3. suites/zero-shot-20.toml, run once per setting only to report it (nothing is chosen there).
#
#   scripts/flow-validation.sh                       # trains the holdout models if they are missing
#   HOLDOUT=runs/flow-v4-holdout HOLDOUT_B=runs/flow-v4-holdout-b HOLDOUT_C=runs/flow-v4-holdout-c \
#       HOLDOUT_D=runs/flow-v4-holdout-d BIN=target/release/posebench scripts/flow-validation.sh
#   SKIP_EXISTING=1 scripts/flow-validation.sh       # only the runs that have no metrics.json yet
#   REPORT_ONLY=1 BIN=target/release/posebench scripts/flow-validation.sh   # tables only
#   MODEL=runs/flow-train OUT=runs/flow-validation-new scripts/flow-validation.sh   # a retrained model
#   MODEL=runs/flow-train HOLDOUT=runs/flow-holdout HOLDOUT_B=runs/flow-holdout-b \
#       HOLDOUT_C=runs/flow-holdout-c HOLDOUT_D=runs/flow-holdout-d HOLDOUT_CONFIG=reports/archive/configs/flow-v3-holdout \
#       OUT=runs/flow-validation-v3 REPORT=reports/archive/flow-validation-v3.md scripts/flow-validation.sh
#       # another recipe with its own fold models: flow-v3's (reports/archive/configs/flow-v3*.toml); GRID=relabel
#       # runs the relabelling grid only (what the rule chooses among)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/flow-validation-v4}
HOLDOUT=${HOLDOUT:-runs/flow-v4-holdout}
HOLDOUT_B=${HOLDOUT_B:-runs/flow-v4-holdout-b}
HOLDOUT_C=${HOLDOUT_C:-runs/flow-v4-holdout-c}
HOLDOUT_D=${HOLDOUT_D:-runs/flow-v4-holdout-d}
# The fold models' configs, trained where a HOLDOUT* folder has no model: PREFIX.toml, PREFIX-b.toml, ...
HOLDOUT_CONFIG=${HOLDOUT_CONFIG:-configs/flow-holdout}
# MODEL: the model of train-validation and zero-shot-20 (a trained folder; default the committed one).
MODEL=${MODEL:-committed}
REPORT=${REPORT:-reports/flow-validation.md}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"
# The committed inference settings (predictor/weights/geometric-flow.json), passed explicitly so that the
# holdout models run with them too.
mapfile -t COMMITTED < <(python3 scripts/flow_report.py)
# REPORT_ONLY=1: rewrite the tables from the runs already in $OUT.
if [ -z "${REPORT_ONLY:-}" ]; then
for fold in "":"$HOLDOUT" -b:"$HOLDOUT_B" -c:"$HOLDOUT_C" -d:"$HOLDOUT_D"; do
    dir=${fold#*:}
    if [ ! -f "$dir/flow.safetensors" ]; then
        "$BIN" train "$HOLDOUT_CONFIG${fold%%:*}.toml" --out "$dir" > "$OUT/holdout${fold%%:*}.train.log" 2>&1
    fi
done

run() { # name suite model(committed|dir) flow-set...
    local name=$1 suite=$2 model=$3
    shift 3
    if [ -n "${SKIP_EXISTING:-}" ] && [ -f "$OUT/$name/metrics.json" ]; then
        return
    fi
    local args=(run "suites/$suite.toml" --out "$OUT/$name")
    if [ "$model" = geometric ]; then
        args+=(--predictor geometric)
    else
        args+=(--predictor geometric+flow)
        [ "$model" = committed ] || args+=(--flow-model "$model")
        for kv in "$@"; do args+=(--flow-set "$kv"); done
    fi
    "$BIN" "${args[@]}" > "$OUT/$name.log" 2>&1 || true
}

for suite in train-validation holdout-validation holdout-b-validation holdout-c-validation \
    holdout-d-validation zero-shot-20 holdout-validation-2 holdout-b-validation-2 holdout-c-validation-2 \
    holdout-d-validation-2; do
    model=$MODEL
    case $suite in
        holdout-validation*) model=$HOLDOUT ;;
        holdout-b-validation*) model=$HOLDOUT_B ;;
        holdout-c-validation*) model=$HOLDOUT_C ;;
        holdout-d-validation*) model=$HOLDOUT_D ;;
    esac
    run "$suite-geometric" "$suite" geometric
    run "$suite-default" "$suite" "$model" "${COMMITTED[@]}"
    for c in 0 0.25 0.375 0.5 0.625 0.75 1.0; do
        run "$suite-conf$c" "$suite" "$model" relabel=any "min_confidence=$c"
    done
    for k in 0 1.0 1.25; do
        for c in 0 0.5 0.625 0.75 0.875 1.0; do
            run "$suite-up-k$k-c$c" "$suite" "$model" relabel=up_axis "tip_ratio=$k" "min_confidence=$c"
        done
    done
    # The second draws (and with GRID=relabel every suite): the relabelling settings only, what the
    # rule chooses among.
    case $suite in *-2) continue ;; esac
    [ "${GRID:-}" = relabel ] && continue
    run "$suite-raw" "$suite" "$model" refine=none box=learned min_confidence=0
    run "$suite-completed" "$suite" "$model" box=completed relabel=any min_confidence=0
    run "$suite-learnedbox" "$suite" "$model" box=learned relabel=any min_confidence=0
    run "$suite-centre" "$suite" "$model" box=centre "${COMMITTED[@]}"
done
fi

python3 - "$OUT" "$HOLDOUT" "$HOLDOUT_B" "$HOLDOUT_C" "$HOLDOUT_D" "${COMMITTED[*]}" "$MODEL" "$HOLDOUT_CONFIG" \
    > "$REPORT" <<'PY'
import json, os, sys
sys.path.insert(0, "scripts")
import flow_report
out, holdout, holdout_b, holdout_c, holdout_d, committed, model, holdout_config = sys.argv[1:9]
model = "the committed model" if model == "committed" else f"the model in `{model}`"
rows = [
    ("geometric (training-free baseline)", "geometric"),
    (f"flow, committed settings (snap, fitted box, {committed})", "default"),
]
rows += [(f"flow, relabel any, min_confidence {c}" + (" (the network's own labelling)" if c == "0" else ""),
          f"conf{c}") for c in ["0", "0.25", "0.375", "0.5", "0.625", "0.75", "1.0"]]
rows += [(f"flow, relabel up_axis, tip_ratio {k}, min_confidence {c}", f"up-k{k}-c{c}")
         for k in ["0", "1.0", "1.25"] for c in ["0", "0.5", "0.625", "0.75", "0.875", "1.0"]]
rows += [
    ("flow, raw network output (refine none, learned box)", "raw"),
    ("flow, box completed (learned extents grow the fit), relabel any, no fallback", "completed"),
    ("flow, box learned (snapped rotation), relabel any, no fallback", "learnedbox"),
    ("flow, box centre (learned centre, fitted extents), committed relabelling", "centre"),
]
# The four folds: suite stem, held-out categories, model folder.
folds = [("holdout", "ketchup_bottle, tissue_box, frying_pan", holdout),
         ("holdout-b", "egg_carton, book, salt_shaker", holdout_b),
         ("holdout-c", "banana, tea_box, parcel_tube", holdout_c),
         ("holdout-d", "spray_bottle, candle, jerrycan", holdout_d)]
holdout_suites = [f"{f}-validation{d}" for f, _, _ in folds for d in ("", "-2")]
suites = [("train-validation", "train-split categories, unseen scenes")]
suites += [(f"{f}-validation", f"{cats}: unseen by the {f} model") for f, cats, _ in folds]
suites += [("zero-shot-20", "the benchmark (reported, not tuned on)")]
suites += [(f"{f}-validation-2", f"second draw of {f}-validation (seed 101, 24 scenes)") for f, _, _ in folds]
print("# How the flow model's inference settings were chosen\n")
print("Produced by `scripts/flow-validation.sh`. Settings are chosen on the validation suites, never on "
      "zero-shot-20, which is shown only to report it. `train-validation` and `zero-shot-20` use "
      f"{model}. The holdout suites are a four-fold category-level validation: the twelve train "
      "categories in four folds of three, each fold left out of one model's data — the same recipe "
      "with `[data] holdout_categories` (" + ", ".join(
          f"`{holdout_config}{f[len('holdout'):]}.toml` in `{d}`" for f, _, d in folds)
      + ") — and run on two draws of scenes no training uses, so that its categories are unseen, as the "
      "zero-shot ones are.\n")


def summary(suite, name):
    p = os.path.join(out, f"{suite}-{name}", "metrics.json")
    return json.load(open(p))["summary"] if os.path.exists(p) else None


def mean(suites, name, key):
    s = [summary(x, name) for x in suites]
    return None if None in s else 100 * sum(x[key] for x in s) / len(s)


# The rule, fixed before any flow result on folds C and D (their models were still training): the
# highest mean VUS@5°5cm over the eight holdout suites (four folds of unseen categories, two draws
# each, each suite weighing the same); within 0.1 of it, the highest train-validation VUS@5°5cm, then
# the highest mean AUC@50 over the eight; exact ties, the first listed. Only settings that keep the fitted box compete. (Until folds C and D,
# the rule used folds A and B's first draws and their second draws only to break ties; with four folds
# there is data enough to use every draw, and the second draws had shown that one draw is not enough:
# the up-axis decision's lead over the fallback flipped sign between them.)
cands = [(label, name) for label, name in rows if name.startswith(("conf", "up-"))]
scored = []
for label, name in cands:
    crit = (mean(holdout_suites, name, "VUS_5d5cm"), mean(["train-validation"], name, "VUS_5d5cm"),
            mean(holdout_suites, name, "AUC_IoU50"))
    if None not in crit:
        scored.append((label, name) + crit)
if scored:
    top = max(x[2] for x in scored)
    best = max((x for x in scored if x[2] >= top - 0.1), key=lambda x: (x[3], x[4]))
    print("## The choice\n")
    print("Rule: the highest mean VUS@5°5cm over the eight holdout suites (four folds, two draws each); "
          "among settings within 0.1 of it, the highest train-validation VUS@5°5cm, then the highest "
          "mean AUC@50 over the eight; exact ties, the first listed. The fold columns are each fold's "
          "mean VUS@5°5cm over its two draws.\n")
    print("| setting | holdout mean VUS@5°5cm (8 suites) | " + " | ".join(f"fold {f}" for f, _, _ in folds)
          + " | train-validation VUS@5°5cm | holdout mean AUC@50 | zero-shot-20 VUS@5°5cm (reported) |")
    print("|:--" + "|--:" * (3 + len(folds) + 1) + "|")
    for label, name, a, b, c in sorted(scored, key=lambda x: -x[2]):
        mark = " **(chosen)**" if label == best[0] else ""
        per_fold = [mean([f"{f}-validation", f"{f}-validation-2"], name, "VUS_5d5cm") for f, _, _ in folds]
        zs = mean(["zero-shot-20"], name, "VUS_5d5cm")
        cells = [f"{a:.2f}"] + ["—" if v is None else f"{v:.2f}" for v in per_fold]
        cells += [f"{b:.2f}", f"{c:.2f}", "—" if zs is None else f"{zs:.2f}"]
        print(f"| {label}{mark} | " + " | ".join(cells) + " |")
    g = mean(holdout_suites, "geometric", "VUS_5d5cm")
    if g is not None:
        print(f"\n`geometric` on the same eight suites: mean VUS@5°5cm {g:.2f}.")
    # What the rule of the previous stops (folds A and B, first draws; second draws for exact ties)
    # would pick, for the record.
    old = []
    for label, name, *_ in scored:
        o = (mean(["holdout-validation", "holdout-b-validation"], name, "VUS_5d5cm"),
             mean(["train-validation"], name, "VUS_5d5cm"),
             mean(["holdout-validation", "holdout-b-validation"], name, "AUC_IoU50"),
             mean(["holdout-validation-2", "holdout-b-validation-2"], name, "VUS_5d5cm"))
        if None not in o:
            old.append((label,) + o)
    if old:
        top = max(x[1] for x in old)
        first = max((x for x in old if x[1] >= top - 0.1), key=lambda x: (x[2], x[3]))
        tied = [x for x in old if x[1:4] == first[1:4]]
        pick = max(enumerate(tied), key=lambda t: (t[1][4], -t[0]))[1]
        print(f"\nThe previous rule (folds A and B's first draws; their second draws for exact ties) picks "
              f"`{pick[0]}`.")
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
