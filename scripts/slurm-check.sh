#!/usr/bin/env bash
# The scale-out path on a real scheduler: installs Slurm from Debian's packages when missing, starts a
# single-node cluster on this machine (munged, slurmctld, slurmd), submits deploy/slurm-array.sh as an
# array job of 3 shards with `posebench merge` as a job that depends on it, waits, and checks that the
# merged metrics.json equals an unsharded run's (timings aside). Needs root (it writes /etc/slurm and
# starts the daemons) and target/release/posebench. Called by .ci/run.
#
#   scripts/slurm-check.sh [SUITE] [PREDICTOR]      # default: suites/zero-shot-20.toml geometric
set -euo pipefail
cd "$(dirname "$0")/.."
suite=${1:-suites/zero-shot-20.toml}
predictor=${2:-geometric}
bin="$PWD/target/release"
[ -x "$bin/posebench" ] || { echo "slurm-check: build target/release/posebench first" >&2; exit 2; }

if ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    export DEBIAN_FRONTEND=noninteractive
    apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null \
        || { apt-get update -qq && apt-get install -y -qq --no-install-recommends slurm-wlm munge >/dev/null; }
fi

work=$(mktemp -d /tmp/posebench-slurm.XXXXXX)
started_munge=
host=$(hostname -s)
cpus=$(nproc)
mem_mb=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 * 9 / 10 ))
cleanup() {
    scancel --quiet --user=root 2>/dev/null || true
    [ -f "$work/slurmd.pid" ] && kill "$(cat "$work/slurmd.pid")" 2>/dev/null || true
    [ -f "$work/slurmctld.pid" ] && kill "$(cat "$work/slurmctld.pid")" 2>/dev/null || true
    [ -n "$started_munge" ] && pkill -x munged 2>/dev/null || true
}
trap cleanup EXIT

echo "== munge"
mkdir -p /run/munge /var/log/munge /var/lib/munge
[ -s /etc/munge/munge.key ] || { dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null; }
chown -R munge:munge /etc/munge /run/munge /var/log/munge /var/lib/munge 2>/dev/null || true
chmod 0400 /etc/munge/munge.key
chmod 0755 /run/munge
if ! munge -n </dev/null >/dev/null 2>&1; then
    # As the munge user when there is one (the key is its), else as root with --force.
    if id munge >/dev/null 2>&1 && command -v runuser >/dev/null; then
        runuser -u munge -- munged
    else
        munged --force
    fi
    started_munge=1
fi
munge -n </dev/null | unmunge >/dev/null

echo "== slurm: one node, $host, $cpus CPUs, $mem_mb MB"
mkdir -p /etc/slurm "$work/spool/ctld" "$work/spool/d"
cat >/etc/slurm/slurm.conf <<CONF
ClusterName=posebench-ci
SlurmctldHost=$host(127.0.0.1)
AuthType=auth/munge
SlurmUser=root
SlurmdUser=root
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
ReturnToService=2
StateSaveLocation=$work/spool/ctld
SlurmdSpoolDir=$work/spool/d
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem_mb State=UNKNOWN
PartitionName=ci Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
slurmctld
slurmd
for _ in $(seq 60); do
    sinfo -h -o %t 2>/dev/null | grep -q -E '^(idle|mix|alloc)' && break
    sleep 1
done
sinfo

echo "== sbatch: 3 shards of $suite with $predictor, then the merge"
out="$work/runs"
export PATH="$bin:$PATH"
# The template asks for 4 CPUs and 8 GB a task (a real cluster's node); this node has $cpus CPUs.
array=$(sbatch --parsable --array=0-2 --cpus-per-task=1 --mem=2G --chdir="$PWD" \
    --output="$work/posebench-%A_%a.log" deploy/slurm-array.sh "$suite" "$predictor" "$out")
merge=$(sbatch --parsable --dependency=afterok:"$array" --kill-on-invalid-dep=yes --cpus-per-task=1 --mem=1G \
    --chdir="$PWD" --output="$work/merge-%j.log" \
    --wrap "posebench merge $out/shard-0 $out/shard-1 $out/shard-2 --out $out/merged")
echo "array job $array, merge job $merge"
deadline=$(( $(date +%s) + 1800 ))
while squeue -h -j "$array,$merge" 2>/dev/null | grep -q .; do
    if [ "$(date +%s)" -gt "$deadline" ]; then
        echo "slurm-check: jobs still queued after 30 min" >&2
        squeue
        exit 1
    fi
    sleep 5
done
for log in "$work"/posebench-*.log "$work"/merge-*.log; do
    echo "--- $(basename "$log")"
    tail -n 3 "$log"
done
[ -s "$out/merged/metrics.json" ] || { echo "slurm-check: no merged metrics.json" >&2; tail -n 20 "$work"/slurmctld.log; exit 1; }

echo "== the unsharded run"
posebench -q run "$suite" --predictor "$predictor" --out "$work/unsharded" >/dev/null
python3 - "$out/merged/metrics.json" "$work/unsharded/metrics.json" <<'PY'
import json, sys
def strip(v):
    if isinstance(v, dict):
        return {k: strip(x) for k, x in v.items() if k != "time_ms_per_object"}
    if isinstance(v, list):
        return [strip(x) for x in v]
    return v
merged, full = (strip(json.load(open(p))) for p in sys.argv[1:3])
if merged != full:
    sys.exit(f"slurm-check: the merged metrics differ from the unsharded run's ({sys.argv[1]} vs {sys.argv[2]})")
s = full["summary"]
print(f"slurm-check: merged == unsharded ({s['n_objects']} objects, AUC@50 {100 * s['AUC_IoU50']:.2f})")
PY
