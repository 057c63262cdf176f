# Shell helpers of the network's evaluation scripts (scripts/flow-network-ablation.sh,
# scripts/flow-recipe.sh); sourced, with BIN set to the posebench binary.

run() { # dir args... — `posebench run args...` into dir, skipped when dir already left its metrics
    local dir=$1
    shift
    [ -f "$dir/metrics.json" ] && return
    rm -rf "$dir"
    "$BIN" run "$@" --progress none --out "$dir" > "$dir.log" 2>&1 || true
}
