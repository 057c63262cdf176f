#!/usr/bin/env bash
# The figures of reports/sensors.md: every depth model and the degraded segmenter measured on
# zero-shot-20's views against the perfect render (`posebench sensors`), then geometric's score on
# zero-shot-20 under each sensor setting. Writes runs/sensors-report/; prints each table. 4 to 6
# minutes on the 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
OUT=${OUT:-runs/sensors-report}
SUITE=${SUITE:-suites/zero-shot-20.toml}
bin=target/release/posebench
cargo build --release --locked -p posebench
mkdir -p "$OUT"
echo "== posebench sensors $SUITE"
"$bin" sensors "$SUITE" --json "$OUT/sensors.json" 2>/dev/null
echo
echo "== geometric on $SUITE under each sensor setting"
echo
echo "| depth | masks | AUC@25 | AUC@50 | AUC@75 | VUS@5°2cm | VUS@5°5cm | Deg | Sht (cm) | n | run wall time, s |"
echo "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"
for setting in perfect:perfect perfect:degraded kinect:degraded stereo:degraded learned-stereo:degraded learned-stereo:perfect; do
  depth=${setting%%:*}
  seg=${setting##*:}
  dir="$OUT/geometric-$depth-$seg"
  start=$(date +%s.%N)
  "$bin" run "$SUITE" --predictor geometric --depth-model "$depth" --segmenter "$seg" --out "$dir" >/dev/null 2>&1
  end=$(date +%s.%N)
  python3 - "$dir/metrics.json" "$depth" "$seg" "$start" "$end" <<'PY'
import json, sys
s = json.load(open(sys.argv[1]))["summary"]
pct = lambda k: 100 * s[k]
print(f"| {sys.argv[2]} | {sys.argv[3]} | {pct('AUC_IoU25'):.2f} | {pct('AUC_IoU50'):.2f} | {pct('AUC_IoU75'):.2f} "
      f"| {pct('VUS_5d2cm'):.2f} | {pct('VUS_5d5cm'):.2f} | {s['deg_mean']:.1f} | {s['sht_mean']:.2f} | {s['n_objects']} "
      f"| {float(sys.argv[5]) - float(sys.argv[4]):.0f} |")
PY
done
