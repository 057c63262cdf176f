"""Table rows of posebench run results for the flow reports (scripts/flow-ablation.sh and
scripts/flow-validation.sh)."""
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
