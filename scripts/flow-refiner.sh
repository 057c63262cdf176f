#!/usr/bin/env bash
# The refiner (`[model] stage = "refine"`) measured on validation suites only — never a zero-shot
# suite —, every row with its paired, scene-level bootstrap 95 % interval (`posebench compare`,
# 1 000 resamples):
#  - capture range: configs/flow.toml as a refiner, `[train] perturb_deg` each of PERTURBS, trained
#    STEPS steps on the committed model's data cache (DATA), run after the committed network with
#    `refine_passes` each of PASSES, against `geometric` and against the network alone (0 passes),
#    and with the box centre from the refiner too (`refiner_centre = true`);
#  - a cascade: after FOLD_PASSES passes of the PERTURB refiner, a second refiner with a narrow
#    capture range (`perturb_deg` each of FINES, STEPS steps), `refiner.refine_passes` each of
#    FINE_PASSES, against `geometric` and against the PERTURB refiner alone (at weight 1);
#  - views: each pass of the PERTURB refiner from more starts (VIEWS, `refine_views:refine_view_deg`
#    pairs), against the PERTURB refiner from the estimate alone, on every suite and fold;
#  - the rotation term's weight: the PERTURB refiner trained with `[train] rotation_weight` each of
#    WEIGHTS (STEPS steps; on the folds FOLD_STEPS, without the fold's categories), `refine_passes`
#    each of PASSES (the folds FOLD_PASSES), against `geometric` and the PERTURB refiner at weight 1;
#  - category-held-out folds: for PERTURB (the capture range chosen above) and FINE (the cascade's
#    second refiner, when set), refiners trained without each fold's categories
#    (`[train] leave_out_categories`, FOLD_STEPS steps) after that fold's network
#    (scripts/flow-recipe.sh's, FOLD_BASE/train-fold-X), on the fold's suite.
# A refined model is a folder: the estimating network's flow.json and flow.safetensors, the
# refiner's in refiner/, the cascade's second refiner's in refiner/refiner/ (links here). Trainings run JOBS at a time with `--threads 1`; an
# interrupted one is resumed. Writes reports/flow-refiner.md.
#
#   scripts/flow-refiner.sh
#   REPORT_ONLY=1 scripts/flow-refiner.sh   # the report from the runs already in $OUT
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/refine}
DATA=${DATA:-runs/flow-v5-data}
STEPS=${STEPS:-20000}
FOLD_STEPS=${FOLD_STEPS:-12000}
PERTURBS=${PERTURBS:-"45 90"}
PERTURB=${PERTURB:-45}
PASSES=${PASSES:-"1 2 3"}
FINES=${FINES-"10 20"}
FINE=${FINE-}
FINE_PASSES=${FINE_PASSES:-"1 2"}
FOLD_FINE_PASSES=${FOLD_FINE_PASSES:-1}
VIEWS=${VIEWS-"4:5 4:10 4:20 7:5 7:10 7:20"}
WEIGHTS=${WEIGHTS-10}
FOLD_PASSES=${FOLD_PASSES:-2}
FOLD_BASE=${FOLD_BASE:-runs/flow-recipe}
JOBS=${JOBS:-2}
VALIDATE_EVERY=${VALIDATE_EVERY:-2000}
SUITES=${SUITES:-"flow-validation train-validation"}
FOLDS=${FOLDS-"a b"}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"

# configs/flow.toml as refiner NAME with perturb_deg D and the extra [train] lines given.
config() {
    local name=$1 deg=$2
    shift 2
    python3 - "$name" "$deg" "$@" <<'PY'
import sys, tomllib
name, deg, extra = sys.argv[1], sys.argv[2], sys.argv[3:]
text = open("configs/flow.toml").read()
tables = [l for l in text.splitlines() if l.startswith("[")]
assert tables[-1] == "[train]", f"configs/flow.toml: [train] must be the last table, not {tables[-1]}"
out, table = [], ""
for line in text.splitlines():
    table = line if line.startswith("[") else table
    if table == "" and line.startswith("name = "):
        line = f'name = "{name}"'
    if table == "[model]" and line.startswith("refine_passes = "):
        continue  # the estimating model's inference setting, not the refiner's (a refiner's is its successor's)
    out.append(line)
    if table == "[model]" and line.startswith("rotation = "):
        out.append('stage = "refine"')
text = "\n".join(out + [f"perturb_deg = {float(deg)}"] + extra) + "\n"
assert tomllib.loads(text)["model"]["stage"] == "refine"
print(text, end="")
PY
}
base=$(python3 -c 'import tomllib; print(tomllib.load(open("configs/flow.toml", "rb"))["name"])')
combine() { # folder base refiner... — the estimating network, each refiner one refiner/ deeper
    local dir=$1 stage f
    shift
    for stage in "$@"; do
        mkdir -p "$dir"
        for f in flow.json flow.safetensors; do
            ln -sfn "$(realpath "$stage/$f")" "$dir/$f"
        done
        dir=$dir/refiner
    done
}
# Each VIEWS setting of MODEL's FOLD_PASSES passes on SUITE, against `geometric` and the run AGAINST.
views() { # suite model against
    local vd name
    for vd in $VIEWS; do
        name="$1-views${vd%:*}-deg${vd#*:}"
        run "$OUT/$name" "suites/$1.toml" --predictor flow --flow-model "$2" --flow-set "refine_passes=$FOLD_PASSES" \
            --flow-set "refine_views=${vd%:*}" --flow-set "refine_view_deg=${vd#*:}"
        compare "$OUT/$1-geometric" "$OUT/$name" geometric
        compare "$OUT/$1-$3" "$OUT/$name" "$3"
    done
}
# MODEL's PASSES passes on SUITE as NAME-passesP, against `geometric` and (when given) the run
# AGAINST-passesP of as many passes.
passes_runs() { # suite model name [against]
    local p
    for p in $PASSES; do
        run "$OUT/$1-$3-passes$p" "suites/$1.toml" --predictor flow --flow-model "$2" --flow-set "refine_passes=$p"
        compare "$OUT/$1-geometric" "$OUT/$1-$3-passes$p" geometric
        [ -z "${4:-}" ] || compare "$OUT/$1-$4-passes$p" "$OUT/$1-$3-passes$p" "$4-passes$p"
    done
}
# `[train] rotation_weight = W`, W as a TOML float.
weight() {
    python3 -c 'import sys; print(f"rotation_weight = {float(sys.argv[1])!r}")' "$1"
}
# shellcheck source=scripts/flow-common.sh
source scripts/flow-common.sh

if [ -z "${REPORT_ONLY:-}" ]; then
    for d in $PERTURBS $FINES; do
        config "$base-refiner$d" "$d" > "$OUT/refiner$d.toml"
        train "$OUT/train-refiner$d" "$OUT/refiner$d.toml" --steps "$STEPS"
    done
    for w in $WEIGHTS; do
        config "$base-refiner$PERTURB-rw$w" "$PERTURB" "$(weight "$w")" > "$OUT/refiner$PERTURB-rw$w.toml"
        train "$OUT/train-refiner$PERTURB-rw$w" "$OUT/refiner$PERTURB-rw$w.toml" --steps "$STEPS"
    done
    for fold in $FOLDS; do
        for d in $PERTURB $FINE; do
            config "$base-refiner$d-fold-$fold" "$d" "leave_out_categories = $(fold_categories "$fold")" \
                > "$OUT/refiner$d-fold-$fold.toml"
            train "$OUT/train-refiner$d-fold-$fold" "$OUT/refiner$d-fold-$fold.toml" --steps "$FOLD_STEPS"
        done
        for w in $WEIGHTS; do
            config "$base-refiner$PERTURB-fold-$fold-rw$w" "$PERTURB" "$(weight "$w")" \
                "leave_out_categories = $(fold_categories "$fold")" > "$OUT/refiner$PERTURB-rw$w-fold-$fold.toml"
            train "$OUT/train-refiner$PERTURB-rw$w-fold-$fold" "$OUT/refiner$PERTURB-rw$w-fold-$fold.toml" \
                --steps "$FOLD_STEPS"
        done
    done
    wait
    for suite in $SUITES; do
        run "$OUT/$suite-geometric" "suites/$suite.toml" --predictor geometric
        run "$OUT/$suite-alone" "suites/$suite.toml" --predictor flow --flow-set refine_passes=0
        compare "$OUT/$suite-geometric" "$OUT/$suite-alone" geometric
        for d in $PERTURBS; do
            combine "$OUT/model-refiner$d" predictor/weights "$OUT/train-refiner$d"
            for p in $PASSES; do
                name="$suite-refiner$d-passes$p"
                run "$OUT/$name" "suites/$suite.toml" --predictor flow --flow-model "$OUT/model-refiner$d" \
                    --flow-set "refine_passes=$p"
                compare "$OUT/$suite-geometric" "$OUT/$name" geometric
                compare "$OUT/$suite-alone" "$OUT/$name" alone
            done
        done
        # The box centre from the refiner's translation head too (`refiner_centre`), at FOLD_PASSES.
        name="$suite-refiner$PERTURB-passes$FOLD_PASSES-centre"
        run "$OUT/$name" "suites/$suite.toml" --predictor flow --flow-model "$OUT/model-refiner$PERTURB" \
            --flow-set "refine_passes=$FOLD_PASSES" --flow-set refiner_centre=true
        compare "$OUT/$suite-geometric" "$OUT/$name" geometric
        compare "$OUT/$suite-alone" "$OUT/$name" alone
        # The cascade: the narrow refiner after FOLD_PASSES passes of the PERTURB one.
        coarse="$OUT/$suite-refiner$PERTURB-passes$FOLD_PASSES"
        for d in $FINES; do
            combine "$OUT/model-cascade$d" predictor/weights "$OUT/train-refiner$PERTURB" "$OUT/train-refiner$d"
            for p in $FINE_PASSES; do
                name="$suite-cascade$d-passes$p"
                run "$OUT/$name" "suites/$suite.toml" --predictor flow --flow-model "$OUT/model-cascade$d" \
                    --flow-set "refine_passes=$FOLD_PASSES" --flow-set "refiner.refine_passes=$p"
                compare "$OUT/$suite-geometric" "$OUT/$name" geometric
                compare "$coarse" "$OUT/$name" "refiner$PERTURB-passes$FOLD_PASSES"
            done
        done
        # Views: each of the PERTURB refiner's FOLD_PASSES passes from more starts (`refine_views`
        # starts `refine_view_deg` apart: VIEWS:DEG of VIEWS), their largest cluster averaged.
        views "$suite" "$OUT/model-refiner$PERTURB" "refiner$PERTURB-passes$FOLD_PASSES"
        # The rotation weight: the PERTURB refiner trained at each of WEIGHTS.
        for w in $WEIGHTS; do
            combine "$OUT/model-refiner$PERTURB-rw$w" predictor/weights "$OUT/train-refiner$PERTURB-rw$w"
            passes_runs "$suite" "$OUT/model-refiner$PERTURB-rw$w" "rw$w" "refiner$PERTURB"
        done
    done
    for fold in $FOLDS; do
        suite="fold-$fold-validation"
        model="$OUT/model-refiner$PERTURB-fold-$fold"
        combine "$model" "$FOLD_BASE/train-fold-$fold" "$OUT/train-refiner$PERTURB-fold-$fold"
        run "$OUT/$suite-geometric" "suites/$suite.toml" --predictor geometric
        run "$OUT/$suite-alone" "suites/$suite.toml" --predictor flow --flow-model "$model" --flow-set refine_passes=0
        compare "$OUT/$suite-geometric" "$OUT/$suite-alone" geometric
        name="$suite-refined"
        run "$OUT/$name" "suites/$suite.toml" --predictor flow --flow-model "$model" --flow-set "refine_passes=$FOLD_PASSES"
        compare "$OUT/$suite-geometric" "$OUT/$name" geometric
        compare "$OUT/$suite-alone" "$OUT/$name" alone
        views "$suite" "$model" refined
        # The rotation weight on the fold: the fold's refiner at weight 1 and at each of WEIGHTS,
        # each number of PASSES.
        [ -z "$WEIGHTS" ] || passes_runs "$suite" "$model" refined
        for w in $WEIGHTS; do
            combine "$OUT/model-refiner$PERTURB-rw$w-fold-$fold" "$FOLD_BASE/train-fold-$fold" \
                "$OUT/train-refiner$PERTURB-rw$w-fold-$fold"
            passes_runs "$suite" "$OUT/model-refiner$PERTURB-rw$w-fold-$fold" "rw$w" refined
        done
        [ -n "$FINE" ] || continue
        combine "$OUT/model-cascade$FINE-fold-$fold" "$FOLD_BASE/train-fold-$fold" \
            "$OUT/train-refiner$PERTURB-fold-$fold" "$OUT/train-refiner$FINE-fold-$fold"
        name="$suite-cascade"
        run "$OUT/$name" "suites/$suite.toml" --predictor flow --flow-model "$OUT/model-cascade$FINE-fold-$fold" \
            --flow-set "refine_passes=$FOLD_PASSES" --flow-set "refiner.refine_passes=$FOLD_FINE_PASSES"
        compare "$OUT/$suite-geometric" "$OUT/$name" geometric
        compare "$OUT/$suite-refined" "$OUT/$name" refined
    done
fi

python3 - "$OUT" "$PERTURBS" "$PASSES" "$PERTURB" "$FOLD_PASSES" "$FOLDS" "$FINES" "$FINE" "$FINE_PASSES" \
    "$FOLD_FINE_PASSES" "$VIEWS" "$WEIGHTS" $SUITES > reports/flow-refiner.md <<'PY'
import json, os, sys
sys.path.insert(0, "scripts")
from flow_report import NET_HEADER, net_cells, paired_deltas, summary
out, perturbs, passes, perturb, fold_passes, folds = (sys.argv[1], sys.argv[2].split(), sys.argv[3].split(),
                                                      sys.argv[4], sys.argv[5], sys.argv[6].split())
fines, fine, fine_passes, fold_fine_passes = sys.argv[7].split(), sys.argv[8], sys.argv[9].split(), sys.argv[10]
views = [v.split(":") for v in sys.argv[11].split()]
weights = sys.argv[12].split()
suites = sys.argv[13:]


def meta(train_dir):
    p = os.path.join(train_dir, "flow.json")
    return json.load(open(p)) if os.path.exists(p) else None


def errs(train_dir):
    m = meta(train_dir)
    if not m:
        return "—"
    return f"{m['validation_input_rot_err_deg']:.1f} → {m['validation_rot_err_deg']:.1f}"


def table(rows, against="alone", against_label="alone"):
    """Rows (suite, label, run name, training folder of the refiner or None), each with its paired
    differences to `geometric` and to the run `against` (for the rows after it); `against` may be a
    function of the row's run name (None: no such difference for that row)."""
    print(f"| suite | model | {NET_HEADER} | Δ VUS@5°5cm vs geometric | Δ Deg vs geometric "
          f"| Δ VUS@5°5cm vs {against_label} | Δ Deg vs {against_label} | refiner's val. err (°) |")
    print("|:--|:--|" + "--:|" * 12)
    for suite, label, name, train_dir in rows:
        d = f"{out}/{suite}-{name}"
        s = summary(d)
        if s is None:
            print(f"| {suite} | {label} | (no run: see {d}.log) |")
            continue
        vs_geo = ["", ""] if name == "geometric" else paired_deltas(f"{d}.vs-geometric.json")
        other = against(name) if callable(against) else against
        vs_alone = ["", ""] if other is None or name in ("geometric", other) else paired_deltas(f"{d}.vs-{other}.json")
        err = "—" if train_dir is None else errs(train_dir)
        print(f"| {suite} | {label} | " + " | ".join(net_cells(s) + vs_geo + vs_alone + [err]) + " |")
    print()


def committed_rows(suite, train_dir):
    """`geometric` and the weight-1 refiner's passes on `suite`: what the cascade and views face."""
    return [(suite, "geometric", "geometric", None),
            (suite, f"refiner {perturb}°, {fold_passes} passes", f"refiner{perturb}-passes{fold_passes}", train_dir)]


committed = meta("predictor/weights")
print("# The refiner: a second network on the observation seen from the first one's estimate\n")
print("Produced by `scripts/flow-refiner.sh` on validation suites only (never a zero-shot suite). A "
      "refiner is configs/flow.toml with `[model] stage = \"refine\"`: the same network, its input the "
      "object's points turned into the frame of the estimate it refines, its heads the residual "
      "rotation (6-D regression) and the box in that frame (at inference its rotation and size are "
      "taken; the centre stays the first network's, which works in the gravity frame, unless "
      "`refiner_centre = true`). It is trained on the cached training "
      "objects seen from simulated estimates — the truth turned about a uniform axis by a uniform "
      "angle up to `[train] perturb_deg` —, and runs after the estimating network "
      f"({committed['name']}, the committed `flow`), `refine_passes` times. No fit, no depth "
      "alignment: the network alone, twice or more. Every row: `posebench run SUITE --predictor flow "
      "--flow-model DIR --flow-set refine_passes=N`, with the paired, scene-level bootstrap 95 % "
      "interval of its difference to `geometric` and to the network alone (0 passes) on the same "
      "scenes (`posebench compare`, 1 000 resamples). AUC, VUS ×100; Deg in degrees; Sht in cm; the "
      "refiner's validation error is `posebench train`'s on its held-out scenes' objects, from the "
      "simulated estimates' mean error to the refined one.\n")
print("## Capture range and passes\n")
rows = []
for s in suites:
    rows += [(s, "geometric", "geometric", None), (s, "network alone (0 passes)", "alone", None)]
    for d in perturbs:
        for p in passes:
            rows.append((s, f"refiner {d}°, {p} pass{'es' if p != '1' else ''}", f"refiner{d}-passes{p}",
                         f"{out}/train-refiner{d}"))
    rows.append((s, f"refiner {perturb}°, {fold_passes} passes, its centre too", f"refiner{perturb}-passes{fold_passes}-centre",
                 f"{out}/train-refiner{perturb}"))
table(rows)
if fines:
    print("## A cascade: a narrow refiner after the wide one\n")
    print(f"After {fold_passes} passes of the {perturb}° refiner (at rotation weight 1, as every refiner "
          "before the rotation-weight section below), a second refiner "
          "trained on estimates at most `perturb_deg` off — what the first leaves of an object it brought "
          "into the right basin — runs `refiner.refine_passes` times (the model folder's "
          "`refiner/refiner/`). Differences to `geometric` and to the first refiner alone.\n")
    rows = []
    for s in suites:
        rows += committed_rows(s, f"{out}/train-refiner{perturb}")
        for d in fines:
            for p in fine_passes:
                rows.append((s, f"+ refiner {d}°, {p} pass{'es' if p != '1' else ''}", f"cascade{d}-passes{p}",
                             f"{out}/train-refiner{d}"))
    table(rows, f"refiner{perturb}-passes{fold_passes}", f"{perturb}° refiner")
if views:
    print("## Views: each pass from more starts\n")
    print(f"Each of the {fold_passes} passes of the {perturb}° refiner also starts from `refine_views − 1` "
          "estimates turned `refine_view_deg` off the current one (about the six signed axes), in one "
          "batch; the refined rotations that agree with the most others within 15° are averaged "
          "(chordal mean) with their sizes — a test-time ensemble of the network. On the folds, each "
          "fold's network and refiner. Differences to `geometric` and to the same refiner from the "
          "estimate alone.\n")
    rows = []
    for s in suites:
        rows += committed_rows(s, None)
        rows += [(s, f"{v} views, {d}° apart", f"views{v}-deg{d}", None) for v, d in views]
    table(rows, f"refiner{perturb}-passes{fold_passes}", f"{perturb}° refiner")
    rows = []
    for f in folds:
        s = f"fold-{f}-validation"
        rows += [(s, "geometric", "geometric", None), (s, f"fold {f.upper()} + refiner", "refined", None)]
        rows += [(s, f"{v} views, {d}° apart", f"views{v}-deg{d}", None) for v, d in views]
    table(rows, "refined", f"{perturb}° refiner")
if weights:
    print("## The rotation term's weight\n")
    print(f"The {perturb}° refiner trained with the loss `rotation_weight · L_R + L_t + L_s` "
          "(`[train] rotation_weight`; every refiner above: 1). A refiner's rotation residuals are small — "
          "its 6-D rotation loss ends near 0.016 at 45°, 0.002 at 10°, against 0.04–0.08 and "
          "0.04–0.06 for the centre and size terms —, so at weight 1 the shared encoder is shaped mostly by the box. "
          "Differences to `geometric` and to the weight-1 refiner at the same number of passes; on "
          "the folds, each fold's network and refiners, both trained without the fold's categories.\n")

    def weight_table(base, runs):
        """Per (suite, label, the weight-1 refiner's training folder, weight W's as a function of W):
        `geometric`, then at each of the passes the weight-1 run `base-passesP` and each weight's
        `rwW-passesP`, the latter against the former."""
        rows = []
        for s, label, base_train, rw_train in runs:
            rows.append((s, "geometric", "geometric", None))
            for p in passes:
                plural = "es" if p != "1" else ""
                rows.append((s, f"{label}, weight 1, {p} pass{plural}", f"{base}-passes{p}", base_train))
                rows += [(s, f"{label}, weight {w}, {p} pass{plural}", f"rw{w}-passes{p}", rw_train(w)) for w in weights]
        table(rows, lambda name: f"{base}-passes{name.split('-passes')[1]}" if name.startswith("rw") else None,
              "weight 1")

    weight_table(f"refiner{perturb}", [(s, f"refiner {perturb}°", f"{out}/train-refiner{perturb}",
                                        lambda w: f"{out}/train-refiner{perturb}-rw{w}") for s in suites])
    weight_table("refined", [(f"fold-{f}-validation", f"fold {f.upper()} + refiner", f"{out}/train-refiner{perturb}-fold-{f}",
                              lambda w, f=f: f"{out}/train-refiner{perturb}-rw{w}-fold-{f}") for f in folds])
    refiner = json.load(open("predictor/weights/flow-refiner.json"))
    print(f"The committed refiner (`predictor/weights/flow-refiner.*`, {refiner['name']}) is trained at "
          f"rotation weight {refiner['train'].get('rotation_weight', 1.0):g} and runs "
          f"{committed['model']['refine_passes']} passes after {committed['name']}.\n")
print("## Category-held-out folds\n")
print(f"Each fold's network (scripts/flow-recipe.sh, trained without the fold's categories) followed by "
      f"a refiner ({perturb}°) trained without them too, {fold_passes} passes, on the fold's suite: "
      "categories neither network has seen.\n")
rows = []
for f in folds:
    s = f"fold-{f}-validation"
    rows += [(s, "geometric", "geometric", None), (s, f"fold {f.upper()} network alone", "alone", None),
             (s, f"fold {f.upper()} + refiner", "refined", f"{out}/train-refiner{perturb}-fold-{f}")]
table(rows)
if fine and folds:
    print(f"The cascade on the folds: the fold's {perturb}° refiner ({fold_passes} passes) followed by a "
          f"{fine}° one trained without the fold's categories too ({fold_fine_passes} "
          f"pass{'es' if fold_fine_passes != '1' else ''}), against the {perturb}° refiner alone.\n")
    rows = []
    for f in folds:
        s = f"fold-{f}-validation"
        rows += [(s, "geometric", "geometric", None),
                 (s, f"fold {f.upper()} + refiner", "refined", f"{out}/train-refiner{perturb}-fold-{f}"),
                 (s, f"fold {f.upper()} + refiner + {fine}° refiner", "cascade", f"{out}/train-refiner{fine}-fold-{f}")]
    table(rows, "refined", f"{perturb}° refiner")
PY
echo "wrote reports/flow-refiner.md"
