#!/usr/bin/env bash
# The render gallery of reports/renders.md: one view per domain of the smoke suite, rendered by this
# build ("after") and, when given, by an older posebench binary ("before"), side by side, downscaled
# to 320×240 and saved as JPEG under reports/renders/. Also prints the appearance figure of
# zero-shot-20 (how many rendered objects are multi-hued).
#
#   scripts/render-gallery.sh [OLD_POSEBENCH_BINARY]
#
# Needs Python 3 with Pillow (scripts/test installs it for the export tests).
set -euo pipefail
cd "$(dirname "$0")/.."
export XDG_RUNTIME_DIR="${XDG_RUNTIME_DIR:-/tmp/posebench-xdg}"
mkdir -p "$XDG_RUNTIME_DIR"
cargo build --release --locked -p posebench
new=target/release/posebench
old="${1:-}"
tmp=$(mktemp -d)
"$new" scenes suites/smoke.toml --out "$tmp/after" --render > /dev/null
if [ -n "$old" ]; then
    "$old" scenes suites/smoke.toml --out "$tmp/before" --render > /dev/null
fi
mkdir -p reports/renders
python3 - "$tmp" <<'PY'
import os, sys
from PIL import Image
tmp = sys.argv[1]
views = [("supermarket-00", "basket_top"), ("household-00", "table"), ("logistics-00", "tote_top")]
for scene, view in views:
    after = Image.open(f"{tmp}/after/scenes/{scene}/{view}_rgb.png").convert("RGB").resize((320, 240), Image.LANCZOS)
    before_path = f"{tmp}/before/scenes/{scene}/{view}_rgb.png"
    if os.path.exists(before_path):
        before = Image.open(before_path).convert("RGB").resize((320, 240), Image.LANCZOS)
        pair = Image.new("RGB", (640, 240))
        pair.paste(before, (0, 0))
        pair.paste(after, (320, 0))
    else:
        pair = after
    out = f"reports/renders/{scene.split('-')[0]}.jpg"
    pair.save(out, quality=85)
    print(out, os.path.getsize(out), "bytes")
PY
"$new" scenes suites/zero-shot-20.toml --out "$tmp/zs20" --render | grep appearance
rm -rf "$tmp"
