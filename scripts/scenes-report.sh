#!/usr/bin/env bash
# The figures of reports/scenes.md: zero-shot-20's scenes and their pose distribution, and oracle,
# geometric and flow on zero-shot-20 (the paper's perception) and zero-shot-20-ideal (perfect
# sensors). Writes runs/scenes-report/; prints each table. About 6 minutes on the 2-core machine.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
OUT=${OUT:-runs/scenes-report}
bin=target/release/posebench
cargo build --release --locked -p posebench
mkdir -p "$OUT"
echo "== scenes of zero-shot-20 (wall time, max RSS)"
/usr/bin/time -f "%e s wall, %M kB max RSS" "$bin" scenes suites/zero-shot-20.toml --out "$OUT/zs20-scenes" | tail -1
"$bin" poses "$OUT/zs20-scenes"
for p in oracle geometric flow; do
  echo "== zero-shot-20, $p"
  "$bin" run suites/zero-shot-20.toml --predictor "$p" --out "$OUT/zs20-$p" 2>/dev/null | head -3
done
"$bin" poses "$OUT/zs20-geometric"
for p in geometric flow; do
  echo "== zero-shot-20-ideal, $p"
  "$bin" run suites/zero-shot-20-ideal.toml --predictor "$p" --out "$OUT/zs20-ideal-$p" 2>/dev/null | head -3
done
