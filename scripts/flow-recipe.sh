#!/usr/bin/env bash
# The committed recipe (configs/flow.toml) checked three ways on validation suites — never a
# zero-shot suite —, every row with its paired, scene-level bootstrap 95 % interval
# (`posebench compare`, 1 000 resamples):
#  - training seeds: the recipe at its full steps with `[train] seed` 8 and 9, next to the committed
#    model (seed 7): mean and spread;
#  - data scale: `[train] data_fraction` ¼ and ½ at STEPS steps, next to the whole data set at STEPS
#    steps (FULL, the rotation-head ablation's 6-D model of scripts/flow-network-ablation.sh);
#  - category-held-out folds: `[train] leave_out_categories` = the categories of
#    suites/fold-{a,b}-validation.toml at STEPS steps; each fold model on its fold's suite, against
#    `geometric` and, paired on the same objects, against the ×½ model, which saw those categories
#    in about as much data (what not having seen a category costs); and the fusion ablation on
#    the folds: for each FOLD:FUSION of FUSION_RUNS, that fold's model with `[model] fusion` =
#    FUSION, against the FiLM one.
# All trainings read one data cache (DATA) and run JOBS at a time with `--threads 1`; an interrupted
# one is resumed. Writes reports/flow-recipe.md.
#
#   scripts/flow-recipe.sh
#   REPORT_ONLY=1 scripts/flow-recipe.sh   # the report from the runs already in $OUT
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-12000}
OUT=${OUT:-runs/flow-recipe}
DATA=${DATA:-runs/flow-v5-data}
FULL=${FULL:-runs/flow-network-ablation/train-regression6d}
JOBS=${JOBS:-2}
SUITES=${SUITES:-"flow-validation train-validation"}
FOLDS="a b"
FUSION_RUNS=${FUSION_RUNS:-"b:geometry_only b:concat a:geometry_only a:semantic_only"}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"

# configs/flow.toml as NAME with [train] seed SEED and the extra [train] lines given.
config() {
    local name=$1 seed=$2
    shift 2
    python3 - "$name" "$seed" "$@" <<'PY'
import sys, tomllib
name, seed, extra = sys.argv[1], sys.argv[2], sys.argv[3:]
text = open("configs/flow.toml").read()
tables = [l for l in text.splitlines() if l.startswith("[")]
assert tables[-1] == "[train]", f"configs/flow.toml: [train] must be the last table, not {tables[-1]}"
out, table = [], ""
for line in text.splitlines():
    table = line if line.startswith("[") else table
    if table == "" and line.startswith("name = "):
        line = f'name = "{name}"'
    if table == "[train]" and line.startswith("seed = "):
        line = f"seed = {seed}"
    out.append(line)
text = "\n".join(out + extra) + "\n"
tomllib.loads(text)  # refuse to write a file that does not parse
print(text, end="")
PY
}
base=$(python3 -c 'import tomllib; print(tomllib.load(open("configs/flow.toml", "rb"))["name"])')
# shellcheck source=scripts/flow-common.sh
source scripts/flow-common.sh

if [ -z "${REPORT_ONLY:-}" ]; then
    for seed in 8 9; do
        config "$base-seed$seed" "$seed" > "$OUT/seed$seed.toml"
        train "$OUT/train-seed$seed" "$OUT/seed$seed.toml"
    done
    for f in 0.25 0.5; do
        config "$base-data$f-$STEPS" 7 "data_fraction = $f" > "$OUT/data$f.toml"
        train "$OUT/train-data$f" "$OUT/data$f.toml" --steps "$STEPS"
    done
    for fold in $FOLDS; do
        config "$base-fold-$fold-$STEPS" 7 "leave_out_categories = $(fold_categories "$fold")" > "$OUT/fold-$fold.toml"
        train "$OUT/train-fold-$fold" "$OUT/fold-$fold.toml" --steps "$STEPS"
    done
    for r in $FUSION_RUNS; do
        fold=${r%%:*} fusion=${r#*:}
        config "$base-fold-$fold-$STEPS-$fusion" 7 "leave_out_categories = $(fold_categories "$fold")" |
            sed -E "s/^fusion = .*/fusion = \"$fusion\"/" > "$OUT/fold-$fold-$fusion.toml"
        train "$OUT/train-fold-$fold-$fusion" "$OUT/fold-$fold-$fusion.toml" --steps "$STEPS"
    done
    wait
    models="committed:predictor/weights seed8:$OUT/train-seed8 seed9:$OUT/train-seed9"
    models+=" data0.25:$OUT/train-data0.25 data0.5:$OUT/train-data0.5 data1:$FULL"
    for suite in $SUITES; do
        run "$OUT/$suite-geometric" "suites/$suite.toml" --predictor geometric
        for m in $models; do
            run "$OUT/$suite-${m%%:*}" "suites/$suite.toml" --predictor flow --flow-model "${m#*:}"
            compare "$OUT/$suite-geometric" "$OUT/$suite-${m%%:*}" geometric
        done
    done
    for fold in $FOLDS; do
        suite="fold-$fold-validation"
        run "$OUT/$suite-geometric" "suites/$suite.toml" --predictor geometric
        for m in "fold:$OUT/train-fold-$fold" "data0.5:$OUT/train-data0.5" "data1:$FULL"; do
            run "$OUT/$suite-${m%%:*}" "suites/$suite.toml" --predictor flow --flow-model "${m#*:}"
            compare "$OUT/$suite-geometric" "$OUT/$suite-${m%%:*}" geometric
        done
        compare "$OUT/$suite-data0.5" "$OUT/$suite-fold" data0.5
    done
    for r in $FUSION_RUNS; do
        fold=${r%%:*} fusion=${r#*:}
        suite="fold-$fold-validation"
        run "$OUT/$suite-fold-$fusion" "suites/$suite.toml" --predictor flow --flow-model "$OUT/train-fold-$fold-$fusion"
        compare "$OUT/$suite-geometric" "$OUT/$suite-fold-$fusion" geometric
        compare "$OUT/$suite-fold" "$OUT/$suite-fold-$fusion" film
    done
fi

python3 - "$OUT" "$STEPS" "$FULL" "$FUSION_RUNS" $SUITES > reports/flow-recipe.md <<'PY'
import json, os, statistics, sys
sys.path.insert(0, "scripts")
from flow_report import NET_HEADER, net_cells, paired_deltas, summary
out, steps, full, suites = sys.argv[1], sys.argv[2], sys.argv[3], sys.argv[5:]
fusion_runs = [r.split(":") for r in sys.argv[4].split()]


def meta(train_dir):
    p = os.path.join(train_dir, "flow.json")
    return json.load(open(p)) if os.path.exists(p) else None


def val_err(train_dir):
    m = meta(train_dir)
    return f"{m['validation_rot_err_deg']:.1f}" if m else "—"


def table(suite_rows):
    print(f"| suite | model | {NET_HEADER} | Δ VUS@5°5cm vs geometric | Δ Deg vs geometric | val. rot. err (°) |")
    print("|:--|:--|" + "--:|" * 9)
    for suite, label, name, train_dir in suite_rows:
        d = f"{out}/{suite}-{name}"
        s = summary(d)
        if s is None:
            print(f"| {suite} | {label} | (no run: see {d}.log) |")
            continue
        deltas = ["", ""] if name == "geometric" else paired_deltas(f"{d}.vs-geometric.json")
        err = "—" if train_dir is None else val_err(train_dir)
        print(f"| {suite} | {label} | " + " | ".join(net_cells(s) + deltas + [err]) + " |")
    print()


committed = meta("predictor/weights")
print("# The committed recipe: training seeds, data scale and category-held-out folds\n")
print("Produced by `scripts/flow-recipe.sh` on validation suites only (never a zero-shot suite). The "
      f"recipe is `configs/flow.toml` ({committed['name']}: rotation = {committed['model']['rotation']}, "
      f"{committed['train']['steps']} steps); every training reads the committed model's data cache "
      f"({committed['n_train']} training objects). Every row: `posebench run SUITE --predictor flow --flow-model DIR`, with the "
      "paired, scene-level bootstrap 95 % interval of its difference to `geometric` on the same scenes "
      "(`posebench compare`, 1 000 resamples). AUC, VUS ×100; Deg in degrees; Sht in cm; the validation "
      "rotation error is `posebench train`'s, on its held-out scenes (the left-out categories excluded "
      "for a fold model).\n")

print("## Training seeds\n")
print(f"The recipe at its full {committed['train']['steps']} steps, `[train] seed` (initialisation, "
      "batches, draws) 7 (the committed model), 8 and 9; the data are the same.\n")
seeds = [("committed (seed 7)", "committed", "predictor/weights"),
         ("seed 8", "seed8", f"{out}/train-seed8"), ("seed 9", "seed9", f"{out}/train-seed9")]
table([row for s in suites for row in [(s, "geometric", "geometric", None)] + [(s, l, n, t) for l, n, t in seeds]])
print("| suite | metric | mean over seeds | sd | min | max |")
print("|:--|:--|--:|--:|--:|--:|")
for s in suites:
    got = [summary(f"{out}/{s}-{n}") for _, n, _ in seeds]
    if any(g is None for g in got):
        print(f"| {s} | (a seed's run is missing) |")
        continue
    for k, label, f in [("VUS_5d5cm", "VUS@5°5cm", 100), ("deg_mean", "Deg", 1), ("AUC_IoU50", "AUC@50", 100)]:
        v = [g[k] * f for g in got]
        print(f"| {s} | {label} | {statistics.mean(v):.2f} | {statistics.stdev(v):.2f} | {min(v):.2f} | {max(v):.2f} |")
errs = [meta(t)["validation_rot_err_deg"] for _, _, t in seeds if meta(t)]
if len(errs) == 3:
    print(f"| training's held-out scenes | rotation error (°) | {statistics.mean(errs):.2f} | "
          f"{statistics.stdev(errs):.2f} | {min(errs):.2f} | {max(errs):.2f} |")
print()

print("## Data scale\n")
print(f"`[train] data_fraction` ×¼, ×½ and ×1 of the cached training objects (a seeded draw of objects "
      f"over every scene; the ×¼ among the ×½), each trained {steps} steps from seed 7 — the same steps, "
      f"so the smaller sets are seen more often. ×1 is `{full}`.\n")
scale = [("×¼", "data0.25", f"{out}/train-data0.25"), ("×½", "data0.5", f"{out}/train-data0.5"),
         ("×1", "data1", full)]
table([row for s in suites for row in [(s, "geometric", "geometric", None)] + [(s, l, n, t) for l, n, t in scale]])

print("## Category-held-out folds\n")
print("The 47 train-split categories split in two (`suites/fold-a-validation.toml`: 24, "
      "`suites/fold-b-validation.toml`: 23); each fold model is trained without its fold's categories "
      f"(`[train] leave_out_categories`: their objects stand in the scenes as clutter, never as targets), "
      f"{steps} steps from seed 7, and run on its fold's suite — train-split meshes and procedural "
      "categories it has never been trained on, on unseen scenes. The ×½ model saw every category "
      "in about as many objects; its row and the paired difference say what not having seen the "
      "category costs.\n")
table([row for fold in "ab" for row in [
    (f"fold-{fold}-validation", "geometric", "geometric", None),
    (f"fold-{fold}-validation", f"fold {fold.upper()} (categories unseen)", "fold", f"{out}/train-fold-{fold}"),
    (f"fold-{fold}-validation", "×½ (categories seen)", "data0.5", f"{out}/train-data0.5"),
    (f"fold-{fold}-validation", "×1 (categories seen)", "data1", full)]])
print("| suite | unseen − seen (fold − ×½), paired | Δ VUS@5°5cm | Δ Deg |")
print("|:--|:--|--:|--:|")
for fold in "ab":
    d = f"{out}/fold-{fold}-validation-fold.vs-data0.5.json"
    print(f"| fold-{fold}-validation | fold {fold.upper()} − ×½ | " + " | ".join(paired_deltas(d)) + " |")

fusion_folds = sorted({fold for fold, _ in fusion_runs}, key=lambda f: "ba".index(f) if f in "ba" else 2)
if fusion_runs:
    print("\n## Fusion on the category-held-out folds\n")
    print(f"Each fold's model ({steps} steps, seed 7) with `[model] fusion` changed, run on its fold's "
          "suite (categories it never saw; their names' text is dropped at inference, "
          "`unseen_text = \"drop\"`, so the semantic stream has colour and the masked crop only). "
          "FiLM is the recipe's.\n")
    rows = []
    for fold in fusion_folds:
        suite = f"fold-{fold}-validation"
        rows += [(suite, "geometric", "geometric", None), (suite, "FiLM (the recipe)", "fold", f"{out}/train-fold-{fold}")]
        rows += [(suite, f"fusion = {f}", f"fold-{f}", f"{out}/train-fold-{fold}-{f}") for g, f in fusion_runs if g == fold]
    table(rows)
    print("| suite | variant − FiLM, paired | Δ VUS@5°5cm | Δ Deg |")
    print("|:--|:--|--:|--:|")
    for fold in fusion_folds:
        suite = f"fold-{fold}-validation"
        for g, f in fusion_runs:
            if g == fold:
                print(f"| {suite} | {f} − FiLM | " + " | ".join(paired_deltas(f"{out}/{suite}-fold-{f}.vs-film.json")) + " |")
PY
echo "wrote reports/flow-recipe.md"
