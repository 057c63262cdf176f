#!/usr/bin/env bash
# zero-shot-20's scene targets on other draws: the suite with another seed, run with the oracle under
# ideal sensors (the evaluated set does not depend on the sensors), then `posebench poses`.
# Usage: scripts/scenes-seeds.sh [SEED…] (default 1 2 3). Writes runs/scenes-seeds/; ~20 s a seed.
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-$(mktemp -d)}"
OUT=${OUT:-runs/scenes-seeds}
bin=target/release/posebench
cargo build --release --locked -p posebench
mkdir -p "$OUT"
for seed in "${@:-1 2 3}"; do
  for s in $seed; do
    # The copy sits beside the original so that its relative asset path still resolves.
    suite="suites/.zero-shot-20-seed-$s.toml"
    sed "s/^seed = .*/seed = $s/" suites/zero-shot-20.toml > "$suite"
    "$bin" run "$suite" --predictor oracle --depth-model perfect --segmenter perfect --out "$OUT/seed-$s" >/dev/null 2>&1 \
      || { rm -f "$suite"; echo "seed $s: run failed" >&2; exit 1; }
    rm -f "$suite"
    echo "== seed $s"
    "$bin" poses "$OUT/seed-$s" | grep -E '^\| all|views'
  done
done
