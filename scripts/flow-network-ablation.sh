#!/usr/bin/env bash
# Ablations of the network-alone `flow` (the recipe of configs/flow.toml) on the validation suites —
# never a zero-shot suite — every row with the paired, scene-level bootstrap 95 % interval of its
# difference to `geometric` under the same sensors (`posebench compare`, 1 000 resamples):
#  - trained variants: configs/flow.toml with one `[model]` setting changed, STEPS steps each (the
#    schedule scaled to STEPS), all on one data cache (DATA), so they differ in that setting only;
#  - the committed model (predictor/weights/flow.*) as the benchmark runs it;
#  - inference variants: Heun steps 1/3/10 of the flow-head variant (`flow`), and perfect depth in
#    place of the suites' learned stereo for each trained variant and the committed model (against
#    `geometric` on perfect depth).
# Writes reports/flow-network-ablation.md.
#
#   STEPS=6000 scripts/flow-network-ablation.sh
#   VARIANTS="flow:rotation:flow regression6d:rotation:regression6d" STEPS=6000 scripts/flow-network-ablation.sh
#   REPORT_ONLY=1 scripts/flow-network-ablation.sh   # the table from the runs already in $OUT
set -euo pipefail
cd "$(dirname "$0")/.."
STEPS=${STEPS:-6000}
OUT=${OUT:-runs/flow-network-ablation}
DATA=${DATA:-runs/flow-v5-data}
SUITES=${SUITES:-"flow-validation train-validation"}
# name:key:value — the trained variants (the first is the recipe itself at STEPS).
VARIANTS=${VARIANTS-"flow:rotation:flow regression6d:rotation:regression6d"}
export XDG_RUNTIME_DIR=${XDG_RUNTIME_DIR:-/tmp}
if [ -z "${BIN:-}" ]; then
    cargo build --release -p posebench --locked
    BIN=target/release/posebench
fi
mkdir -p "$OUT"

# shellcheck source=scripts/flow-common.sh
source scripts/flow-common.sh

if [ -z "${REPORT_ONLY:-}" ]; then
    for v in $VARIANTS; do
        IFS=: read -r name key value <<< "$v"
        [ -f "$OUT/train-$name/flow.safetensors" ] && continue
        sed -E -e "s/^$key = .*/$key = \"$value\"/" -e "s/^name = \"(.*)\"/name = \"\\1-$name-$STEPS\"/" \
            configs/flow.toml > "$OUT/$name.toml"
        "$BIN" train "$OUT/$name.toml" --steps "$STEPS" --data "$DATA" --validate-every 1000 \
            --out "$OUT/train-$name" > "$OUT/train-$name.log" 2>&1
    done
    names=$(for v in $VARIANTS; do echo "${v%%:*}"; done)
    for suite in $SUITES; do
        s="suites/$suite.toml"
        run "$OUT/$suite-geometric" "$s" --predictor geometric
        run "$OUT/$suite-geometric-perfect" "$s" --predictor geometric --depth-model perfect
        run "$OUT/$suite-committed" "$s" --predictor flow
        run "$OUT/$suite-committed-perfect" "$s" --predictor flow --depth-model perfect
        for name in $names; do
            run "$OUT/$suite-$name" "$s" --predictor flow --flow-model "$OUT/train-$name"
            run "$OUT/$suite-$name-perfect" "$s" --predictor flow --flow-model "$OUT/train-$name" --depth-model perfect
        done
        if [ -f "$OUT/train-flow/flow.safetensors" ]; then
            for n in 1 3 10; do
                run "$OUT/$suite-flow-steps$n" "$s" --predictor flow --flow-model "$OUT/train-flow" --flow-steps "$n"
            done
        fi
        for c in committed $names flow-steps1 flow-steps3 flow-steps10; do
            if [ -d "$OUT/$suite-$c" ]; then compare "$OUT/$suite-geometric" "$OUT/$suite-$c" geometric; fi
        done
        for c in committed $names; do
            compare "$OUT/$suite-geometric-perfect" "$OUT/$suite-$c-perfect" geometric
        done
    done
fi

python3 - "$OUT" "$STEPS" "$VARIANTS" $SUITES > reports/flow-network-ablation.md <<'PY'
import json, os, sys
sys.path.insert(0, "scripts")
from flow_report import NET_HEADER, net_cells, paired_deltas, summary
out, steps, variants, suites = sys.argv[1], sys.argv[2], sys.argv[3].split(), sys.argv[4:]


def val_err(train_dir):
    p = os.path.join(train_dir, "flow.json")
    return f"{json.load(open(p))['validation_rot_err_deg']:.1f}" if os.path.exists(p) else "—"


committed = json.load(open("predictor/weights/flow.json"))
head = committed["model"]["rotation"]
rows = [("geometric (stereo depth)", "geometric", "—"),
        ("geometric (perfect depth)", "geometric-perfect", "—"),
        (f"committed `flow` ({committed['name']}, rotation = {head}, {committed['train']['steps']} steps)",
         "committed", val_err("predictor/weights")),
        ("committed, perfect depth (vs geometric on perfect depth)", "committed-perfect", "—")]
for v in variants:
    name, key, value = v.split(":")
    meta = f"{out}/train-{name}/flow.json"
    # The head each variant was trained with (the recipe's, unless the variant changes it).
    rot = json.load(open(meta))["model"]["rotation"] if os.path.exists(meta) else "?"
    what = f"{key} = {value}" if key == "rotation" else f"{key} = {value} (rotation = {rot})"
    rows.append((f"trained {steps} steps, {what}", name, val_err(f"{out}/train-{name}")))
    rows.append((f"trained {steps} steps, {what}, perfect depth (vs geometric on perfect depth)",
                 f"{name}-perfect", "—"))
    if name == "flow":
        rows += [(f"trained {steps} steps, {key} = {value}, Heun {n}", f"flow-steps{n}", "—") for n in (1, 3, 10)]
print("# The network-alone `flow`: ablations on the validation suites\n")
print("Produced by `scripts/flow-network-ablation.sh` (STEPS=" + steps + "): trained variants of "
      "`configs/flow.toml` with one setting changed, all on one data cache and seed, the schedule "
      "scaled to their steps (Heun 5 steps where the head is the flow), and the committed model. Every row: `posebench run "
      "SUITE --predictor flow`, with its paired, scene-level bootstrap 95 % interval of the difference "
      "to `geometric` under the same sensors. AUC, VUS ×100; Deg in degrees; Sht in cm; the validation "
      "rotation error is `posebench train`'s, on its held-out scenes.\n")
print("| suite | configuration | AUC@50 | VUS@5°2cm | VUS@5°5cm | Deg | Sht (cm) | n "
      "| Δ VUS@5°5cm vs geometric | Δ Deg vs geometric | val. rot. err (°) |")
print("|:--|:--|" + "--:|" * 9)
for suite in suites:
    for label, name, err in rows:
        d = f"{out}/{suite}-{name}"
        s = summary(d)
        if s is None:
            print(f"| {suite} | {label} | (no run: see {d}.log) |")
            continue
        deltas = paired_deltas(f"{d}.vs-geometric.json") if os.path.exists(f"{d}.vs-geometric.json") else ["", ""]
        print(f"| {suite} | {label} | " + " | ".join(net_cells(s) + deltas + [err]) + " |")
PY
echo "wrote reports/flow-network-ablation.md"
