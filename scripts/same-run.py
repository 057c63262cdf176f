#!/usr/bin/env python3
"""Checks that two run folders are byte-identical, timings aside.

    scripts/same-run.py BEFORE_DIR AFTER_DIR

Every file under either folder is compared byte for byte after the values that measure time or name
the machine are masked: in JSON text the values of `stage_ms`, `total_ms`, `predict_ms`,
`time_ms_per_object`, `code_version`, `recorded_unix_s` and `machine`; in `report.md` and
`report.html` the "Time (ms)" column of every table and the wall time. `.posebench.lock` and
`predictor_io/` are skipped. Prints each difference (file, first differing line) and exits 1 when
there is one, 0 when the folders are the same. Used to keep a refactor's outputs unchanged.
"""

import re
import sys
from pathlib import Path

TIMING_KEYS = ["stage_ms", "total_ms", "predict_ms", "time_ms_per_object", "code_version",
               "recorded_unix_s", "machine"]
SKIP = {".posebench.lock"}
SKIP_DIRS = {"predictor_io"}


def mask_json(text: str) -> str:
    for key in TIMING_KEYS:
        # A scalar value, or a flat object (`stage_ms`, `machine`) on one or more lines.
        text = re.sub(r'("%s":\s*)(\{[^{}]*\}|"[^"]*"|[-+0-9.eE]+|null)' % key, r"\1<masked>", text)
    return text


def mask_tables(text: str) -> str:
    out = []
    time_col = None
    for line in text.split("\n"):
        cells = line.split("|")
        if line.lstrip().startswith("|") and len(cells) > 2:
            stripped = [c.strip() for c in cells]
            if "Time (ms)" in stripped:
                time_col = stripped.index("Time (ms)")
            elif time_col is not None and time_col < len(cells) and not set(stripped[time_col]) <= set("-: "):
                cells[time_col] = " <masked> "
            out.append("|".join(cells))
        else:
            if not line.strip():
                time_col = None
            out.append(line)
    text = "\n".join(out)
    text = re.sub(r"<table>.*?</table>", mask_html_table, text, flags=re.S)
    return re.sub(r"Wall time [0-9.]+ s", "Wall time <masked> s", text)


def mask_html_table(m: re.Match[str]) -> str:
    """The "Time (ms)" cell of every row of an HTML table with that header."""
    table = m.group(0)
    rows = re.findall(r"<tr>.*?</tr>", table, flags=re.S)
    if not rows:
        return table
    header = re.findall(r"<t[hd]>(.*?)</t[hd]>", rows[0], flags=re.S)
    if "Time (ms)" not in header:
        return table
    col = header.index("Time (ms)")
    masked_rows = [rows[0]]
    for r in rows[1:]:
        cells = re.findall(r"<t[hd]>.*?</t[hd]>", r, flags=re.S)
        if col < len(cells):
            cells[col] = "<td><masked></td>"
        masked_rows.append("<tr>" + "".join(cells) + "</tr>")
    return "<table>" + "".join(masked_rows) + "</table>"


def masked(path: Path) -> bytes:
    data = path.read_bytes()
    if path.suffix in (".json", ".jsonl"):
        return mask_json(data.decode("utf-8")).encode()
    if path.name in ("report.md", "report.html"):
        return mask_tables(data.decode("utf-8")).encode()
    return data


def files(root: Path) -> set[str]:
    found = set()
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if p.is_file() and p.name not in SKIP and not SKIP_DIRS.intersection(rel.parts):
            found.add(str(rel))
    return found


def first_difference(a: bytes, b: bytes) -> str:
    la, lb = a.split(b"\n"), b.split(b"\n")
    for i, (x, y) in enumerate(zip(la, lb)):
        if x != y:
            return f"line {i + 1}:\n    - {x[:200]!r}\n    + {y[:200]!r}"
    return f"lengths differ: {len(la)} vs {len(lb)} lines"


def main() -> int:
    if len(sys.argv) != 3:
        print(__doc__.strip().split("\n\n")[1], file=sys.stderr)
        return 2
    a, b = Path(sys.argv[1]), Path(sys.argv[2])
    for d in (a, b):
        if not d.is_dir():
            print(f"{d}: not a folder", file=sys.stderr)
            return 2
    fa, fb = files(a), files(b)
    differences = 0
    for name in sorted(fa - fb):
        print(f"only in {a}: {name}")
        differences += 1
    for name in sorted(fb - fa):
        print(f"only in {b}: {name}")
        differences += 1
    for name in sorted(fa & fb):
        x, y = masked(a / name), masked(b / name)
        if x != y:
            differences += 1
            print(f"differs: {name}: {first_difference(x, y)}")
    print(f"{len(fa & fb)} files compared, {differences} differences")
    return 1 if differences else 0


if __name__ == "__main__":
    sys.exit(main())
