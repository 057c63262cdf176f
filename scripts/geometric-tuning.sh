#!/usr/bin/env bash
# How the `geometric` baseline's support-plane parameters were chosen. Runs a grid of
# `--geometric-set` values on the three validation suites (suites/train-validation.toml,
# suites/holdout-validation.toml, suites/holdout-b-validation.toml: the baseline is training-free, so
# all three are validation for it), keeps the committed defaults unless a variant's mean VUS@5°5cm
# over them is more than 0.1 above theirs (then the highest such), and reports zero-shot-20 for every
# row without choosing on it. Writes reports/geometric.md.
#
#   scripts/geometric-tuning.sh                      # builds, runs the grid (~5 min on 2 cores)
#   REPORT_ONLY=1 BIN=target/release/posebench scripts/geometric-tuning.sh
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${OUT:-runs/geometric-tuning}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"
# name: the --geometric-set values (space-separated); "default" is the committed parameters.
VARIANTS=(
    "default:"
    "legacy:max_tilt_deg=25 support=largest support_facing_deg=90 refine_normal=false"
    "largest-t25:support=largest max_tilt_deg=25"
    "largest-t10:support=largest max_tilt_deg=10"
    "largest-t0:support=largest max_tilt_deg=0"
    "highest-t25:max_tilt_deg=25"
    "highest-t10:max_tilt_deg=10"
    "highest-t2:max_tilt_deg=2"
    "facing-off:support_facing_deg=90"
    "facing30:support_facing_deg=30"
    "facing60:support_facing_deg=60"
    "tol3:plane_tol_m=0.003"
    "tol10:plane_tol_m=0.01"
    "ring5:ring_px=5"
    "ring20:ring_px=20"
    "trim2:trim_k=2"
    "trim4:trim_k=4"
)
if [ -z "${REPORT_ONLY:-}" ]; then
    for v in "${VARIANTS[@]}"; do
        name=${v%%:*}
        args=()
        for kv in ${v#*:}; do args+=(--geometric-set "$kv"); done
        for suite in train-validation holdout-validation holdout-b-validation zero-shot-20; do
            "$BIN" run "suites/$suite.toml" --predictor geometric "${args[@]}" --out "$OUT/$suite-$name" \
                > "$OUT/$suite-$name.log" 2>&1 || true
        done
    done
fi
python3 - "$OUT" "${VARIANTS[@]}" > reports/geometric.md <<'PY'
import json, sys
out, variants = sys.argv[1], sys.argv[2:]
suites = ["train-validation", "holdout-validation", "holdout-b-validation"]
def summary(suite, name):
    return json.load(open(f"{out}/{suite}-{name}/metrics.json"))["summary"]
rows = []
for v in variants:
    name, sets = v.split(":", 1)
    val = [summary(s, name) for s in suites]
    zs = summary("zero-shot-20", name)
    vus = sum(100 * m["VUS_5d5cm"] for m in val) / len(val)
    auc = sum(100 * m["AUC_IoU50"] for m in val) / len(val)
    rows.append((name, sets or "(committed defaults)", val, zs, vus, auc))
default = rows[0]
better = [r for r in rows if r[4] > default[4] + 0.1]
chosen = max(better, key=lambda r: (r[4], r[5])) if better else default
print("# The `geometric` baseline: support-plane parameters\n")
print("Produced by `scripts/geometric-tuning.sh`: `posebench run SUITE --predictor geometric "
      "--geometric-set KEY=VALUE …` for each row on the three validation suites (the baseline is "
      "training-free, so every category there is unseen by it). Rule: the committed defaults stay unless "
      "a variant's mean VUS@5°5cm over the three is more than 0.1 above theirs (the resolution of these "
      "suites; then the highest such). zero-shot-20 is reported for every row and chooses nothing. "
      "Cells: AUC@50 / VUS@5°5cm / Deg.\n")
print("| variant | `--geometric-set` | train-validation | holdout-validation | holdout-b-validation "
      "| mean VUS@5°5cm | mean AUC@50 | zero-shot-20 (reported only) |")
print("|---|---|---|---|---|---:|---:|---|")
cell = lambda m: f"{100 * m['AUC_IoU50']:.2f} / {100 * m['VUS_5d5cm']:.2f} / {m['deg_mean']:.1f}"
for name, sets, val, zs, vus, auc in rows:
    mark = " **(chosen)**" if name == chosen[0] else ""
    print(f"| {name}{mark} | `{sets}` | " + " | ".join(cell(m) for m in val) + f" | {vus:.2f} | {auc:.2f} | {cell(zs)} |")
print(f"\nChosen by the rule: **{chosen[0]}**.")
print("""
## What changed, and why

Before (up to commit `1185528`), the support was classic RANSAC: three points, the normal allowed 25°
from world up and not refitted, the plane with the most inliers, every ring point — the `legacy` row
(`Geometric::legacy()`, which reproduces that commit's figures exactly; flow models saved without a
`fit` are run with it). Three faults, the first two seen in the per-object results of zero-shot-20
before any change, the third in the smoke suite after the second was fixed:

- **Tilt.** On a shelf the ring around an object sees a thin strip of board top and its vertical front
  edge; three points of that strip give normals 10–25° off (yoghurt cups, ketchup bottles stood tilted:
  58 supermarket objects between 5° and 30° of rotation error). Refitting the normal by least squares
  helps (`largest-t25`), a tighter limit more (`largest-t10`), a level support most (`largest-t0`).
  Every support in the three domains is level (shelf boards, tables, floors, pallets, box lids), and
  world up is known from the camera calibration, so the default is `max_tilt_deg = 0`; a tilted
  support stays possible with `max_tilt_deg > 0` (three-point RANSAC, normal refitted).
- **Which level.** Around an object on a shelf, the floor or a lower board is often larger in view
  than the board it stands on; the most-populated plane then lies far below, and the height (top point
  above the plane) is inflated (cereal boxes: 10–13 cm centre errors). The default takes the highest
  candidate holding at least a fifth of the ring's points (`support = "highest"`; `largest` is the old
  choice).
- **What a level is made of.** Where the support is out of view (cereal boxes cut by the image's
  bottom edge), the ring's lowest points lie on vertical faces — a neighbour's side, a board's front
  edge — and a horizontal band through them is a "level" of its own. Ring points now count only where
  the depth surface faces up within 45° (its normal from the pixels 2 px right and down;
  `support_facing_deg`, 90 = every point); 30° and 60° give the same figures.

Remaining errors, not fixed: objects cut by the image border (detergent jugs on a top shelf, seen from
below: height from the visible part only, 11–16 cm centre errors) and heavily occluded ones (cereal
boxes at 15 % visible) — amodal extent needs category knowledge the baseline does not have; lying
objects (the baseline stands every object up: 52 zero-shot objects lie).

The margin of the rule (0.1) was written after a first run of this grid: a plain arg-max would take
`trim4` (+0.05 mean VUS@5°5cm), a difference these suites cannot resolve. Each row other than `legacy`
changes one parameter from the defaults.

A `flow` model records the fit it was trained against (`[model.fit]` of its config, `model.fit` of its
`flow.json`; the defaults when absent from a config); the committed model's is these defaults.
""")
PY
echo "wrote reports/geometric.md"
