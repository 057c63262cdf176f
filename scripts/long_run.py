#!/usr/bin/env python3
"""A long unattended run, measured: resident memory at given scene counts, and throughput.

    python3 scripts/long_run.py [--scenes 1000] [--objects 30] [--at 100,1000] [--predictor geometric]
                                [--binary target/release/posebench]

Writes a suite of N scenes (a third per domain, zero-shot categories, the shared asset pack) to
target/long-run/, runs `posebench run` on it (the binary given, a copy if you build meanwhile) with JSON progress, and reads the
process's resident size (VmRSS, and the peak VmHWM) from /proc when the scene counts in --at are
scored. Prints one Markdown table; the figures go into reports/long-run.md by hand.
Standard library only.
"""

import argparse
import json
import os
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def status_kib(pid, key):
    with open(f"/proc/{pid}/status") as f:
        for line in f:
            if line.startswith(key + ":"):
                return int(line.split()[1])
    return -1


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", type=int, default=1000)
    ap.add_argument("--objects", type=int, default=30)
    ap.add_argument("--at", default="100,1000")
    ap.add_argument("--predictor", default="geometric")
    ap.add_argument("--seed", type=int, default=777)
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "posebench"))
    a = ap.parse_args()
    at = sorted({int(x) for x in a.at.split(",") if x})
    work = os.path.join(ROOT, "target", "long-run")
    os.makedirs(work, exist_ok=True)
    suite = os.path.join(work, f"long-{a.scenes}.toml")
    counts = [a.scenes // 3 + (1 if k < a.scenes % 3 else 0) for k in range(3)]
    manifest = os.path.relpath(os.path.join(ROOT, "..", "shared", "assets", "manifest.json"), work)
    with open(suite, "w") as f:
        f.write(f'name = "long-{a.scenes}"\ndescription = "{a.scenes} scenes for the long-run measurement"\n')
        f.write(f'seed = {a.seed}\nsplit = "zero_shot"\nasset_manifests = ["{manifest}"]\n')
        for domain, n in zip(["supermarket", "household", "logistics"], counts):
            f.write(f'\n[[scenes]]\ndomain = "{domain}"\ncount = {n}\nobjects = {a.objects}\n')
    out = os.path.join(work, f"run-{a.scenes}")
    subprocess.run(["rm", "-rf", out], check=True)
    cmd = [a.binary, "run", suite, "--predictor", a.predictor, "--progress", "json", "--bootstrap", "0", "--out", out]
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    rows = []
    first_scored = None
    for line in p.stderr:
        try:
            msg = json.loads(line)
        except ValueError:
            sys.stderr.write(line)
            continue
        if msg.get("progress") != "scored":
            continue
        done = msg["done"]
        now = time.monotonic()
        if first_scored is None:
            first_scored = (now, done)
        if done in at:
            rss, hwm = status_kib(p.pid, "VmRSS"), status_kib(p.pid, "VmHWM")
            rows.append((done, rss, hwm, now - t0))
            print(f"scene {done}: VmRSS {rss / 1024:.0f} MiB, VmHWM {hwm / 1024:.0f} MiB, {now - t0:.0f} s", flush=True)
    code = p.wait()
    total = time.monotonic() - t0
    print(f"\nexit code {code}; {a.scenes} scenes in {total:.0f} s = {a.scenes / total * 60:.2f} scenes/min")
    if first_scored and len(rows) >= 2:
        (d0, _, _, s0), (d1, _, _, s1) = rows[0], rows[-1]
        print(f"scored scenes {d0}..{d1}: {(d1 - d0) / (s1 - s0) * 60:.2f} scenes/min")
    print("\n| scenes scored | resident (VmRSS) | peak (VmHWM) | elapsed |\n|---|---|---|---|")
    for done, rss, hwm, el in rows:
        print(f"| {done} | {rss / 1024:.0f} MiB | {hwm / 1024:.0f} MiB | {el:.0f} s |")
    return code


if __name__ == "__main__":
    sys.exit(main())
