"""Table rows of posebench run results for the flow reports (scripts/flow-ablation.sh,
scripts/flow-validation.sh, scripts/flow-eval.sh, scripts/flow-network-ablation.sh and
scripts/flow-recipe.sh)."""
import json
import os

KEYS = ["AUC_IoU25", "AUC_IoU50", "AUC_IoU75", "VUS_5d2cm", "VUS_5d5cm"]
HEADER = "AUC@25 | AUC@50 | AUC@75 | VUS@5°2cm | VUS@5°5cm | Deg | Sht (cm)"


def header(first, extra=()):
    """The header and alignment lines of a table: `first` column, the metrics, then `extra` columns."""
    cols = [first, HEADER] + list(extra)
    n = 1 + 7 + len(extra)
    return "| " + " | ".join(cols) + " |\n|:--" + "|--:" * (n - 1) + "|"


def row(label, run_dir, log, extra=lambda summary: []):
    """One table line for the run in `run_dir` (its `metrics.json` summary, percentages for the
    fractions), or a line that points at `log` when the run left no metrics."""
    p = os.path.join(run_dir, "metrics.json")
    if not os.path.exists(p):
        return f"| {label} | (run failed: see {log}) |"
    s = json.load(open(p))["summary"]
    cells = [f"{s[k] * 100:.2f}" for k in KEYS] + [f"{s['deg_mean']:.2f}", f"{s['sht_mean']:.2f}"]
    return f"| {label} | " + " | ".join(cells + [str(c) for c in extra(s)]) + " |"


# The columns of the network-alone tables: (summary key, scale) — AUC and VUS ×100, Deg °, Sht cm.
NET_KEYS = [("AUC_IoU50", 100), ("VUS_5d2cm", 100), ("VUS_5d5cm", 100), ("deg_mean", 1), ("sht_mean", 1)]
NET_HEADER = "AUC@50 | VUS@5°2cm | VUS@5°5cm | Deg | Sht (cm) | n"
# The paired differences the network-alone tables give: (summary key, scale).
DELTA_KEYS = [("VUS_5d5cm", 100), ("deg_mean", 1)]


def summary(run_dir):
    """The `metrics.json` summary of the run in `run_dir`, or None when it left none."""
    p = os.path.join(run_dir, "metrics.json")
    return json.load(open(p))["summary"] if os.path.exists(p) else None


def net_cells(s):
    """The NET_HEADER cells of a summary."""
    return [f"{s[k] * f:.2f}" for k, f in NET_KEYS] + [str(s["n_objects"])]


def paired_deltas(compare_json, keys=DELTA_KEYS):
    """`delta [lo, hi]` cells (scaled) of a `posebench compare --json` file for `keys`, refusing an
    unpaired comparison; one cell that says what went wrong when the file is missing or bad."""
    try:
        c = json.load(open(compare_json))
        assert c["pairing"]["paired"], c["pairing"]
        by = {r["key"]: r for r in c["deltas"]}
        cells = []
        for k, f in keys:
            r = by["summary." + k]
            lo, hi = r["interval_95"]
            cells.append(f"{r['delta'] * f:+.2f} [{lo * f:+.2f}, {hi * f:+.2f}]")
        return cells
    except (OSError, KeyError, ValueError, AssertionError) as e:
        return [f"(compare: {e})"] + [""] * (len(keys) - 1)


# The relabelling fields of a flow model's configuration, with their defaults when a config lacks them.
RELABEL_FIELDS = (("relabel", "any"), ("tip_ratio", 0), ("min_confidence", 0))


def relabel_settings(flow_json="predictor/weights/geometric-flow.json"):
    """`(key, value)` of the relabelling fields of the model whose `flow.json` this is (the committed
    one by default); an empty dict's defaults when the file is missing."""
    m = json.load(open(flow_json))["model"] if os.path.exists(flow_json) else {}
    return [(k, m.get(k, d)) for k, d in RELABEL_FIELDS]


if __name__ == "__main__":
    # `python3 scripts/flow_report.py`: the committed relabelling settings as KEY=VALUE lines (for
    # `posebench run --flow-set`).
    for k, v in relabel_settings():
        print(f"{k}={v}")
