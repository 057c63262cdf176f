# Shell helpers of the network's evaluation scripts (scripts/flow-network-ablation.sh,
# scripts/flow-recipe.sh, scripts/flow-refiner.sh); sourced, with BIN set to the posebench binary
# (and for `train`, DATA the data cache, JOBS the trainings at a time, VALIDATE_EVERY the
# validation schedule, 1000 steps when unset).

run() { # dir args... — `posebench run args...` into dir, skipped when dir already left its metrics
    local dir=$1
    shift
    [ -f "$dir/metrics.json" ] && return
    rm -rf "$dir"
    "$BIN" run "$@" --progress none --out "$dir" > "$dir.log" 2>&1 || true
}

compare() { # baseline candidate name — the paired comparison into candidate.vs-name.json
    "$BIN" compare "$1" "$2" --json > "$2.vs-$3.json" 2> /dev/null || true
}

fold_categories() { # the categories of a fold's suite, as a TOML array
    python3 -c 'import json, sys, tomllib; print(json.dumps(tomllib.load(open(sys.argv[1], "rb"))["categories"]))' \
        "suites/fold-$1-validation.toml"
}

train() { # dir config [--steps N] — in the background, skipped when trained, resumed when interrupted
    local dir=$1 cfg=$2
    shift 2
    [ -f "$dir/flow.safetensors" ] && return
    if [ -d "$dir/checkpoint" ]; then
        "$BIN" train --resume "$dir" --threads 1 --data "$DATA" >> "$dir.log" 2>&1 &
    else
        rm -rf "$dir"
        "$BIN" train "$cfg" "$@" --threads 1 --data "$DATA" --validate-every "${VALIDATE_EVERY:-1000}" \
            --out "$dir" > "$dir.log" 2>&1 &
    fi
    while [ "$(jobs -rp | wc -l)" -ge "$JOBS" ]; do wait -n || true; done
}
