#!/usr/bin/env bash
# Sweeps on Slurm for real: starts a single-node cluster (slurm-cluster.sh),
# runs scenarios/sweep-quickstart.toml (8 runs) unsharded, then as a 4-task job
# array (`vbi sweep --slurm --tasks 4 --submit`) with its dependent merge job,
# checks merged = unsharded row for row (wall time excluded) and prints the
# time it took; then re-queues one finished task and checks that it resumed
# (0 runs redone) and the results did not change. Leaves the cluster running
# (VBI_SBATCH for tests/tests/slurm.rs).
set -euo pipefail
cd "$(dirname "$0")/.."
TARGET="${CARGO_TARGET_DIR:-$PWD/target}"

echo "== slurm: single-node cluster"
bash .ci/slurm-cluster.sh

echo "== slurm: vbi and its slave processes (debug build; sweeps run over shm)"
cargo build -q -p orchestrator -p vehicle-proc -p bridge-proc --bins
VBI="$TARGET/debug/vbi"
STUDY=scenarios/sweep-quickstart.toml
D="$TARGET/ci-slurm"
rm -rf "$D" && mkdir -p "$D"

echo "== slurm: unsharded reference"
"$VBI" sweep "$STUDY" --out "$D/unsharded" --jobs 2

echo "== slurm: 4-task job array + merge job"
t0=$(date +%s.%N)
"$VBI" sweep "$STUDY" --out "$D/array" --slurm --tasks 4 --jobs 1 --submit --json | tee "$D/submitted.json"
read -r ARRAY MERGE < <(python3 -c 'import json,sys; s=json.load(open(sys.argv[1]))["submitted"]; print(s["array_job"], s["merge_job"])' "$D/submitted.json")
wait_done() { # job ids…: until none is pending or running (at most 15 min)
  for _ in $(seq 1800); do
    [ -z "$(squeue -h -j "$(IFS=,; echo "$*")" -o %i 2>/dev/null)" ] && return 0
    sleep 0.5
  done
  echo "slurm: jobs $* did not finish"; squeue; return 1
}
wait_done "$ARRAY" "$MERGE"
t1=$(date +%s.%N)
scontrol show job "$MERGE" | grep -q "JobState=COMPLETED" || { scontrol show job "$MERGE"; cat "$D"/array/slurm/logs/*.out; exit 1; }
for i in 1 2 3 4; do
  scontrol show job "${ARRAY}_$i" | grep -q "JobState=COMPLETED" || { cat "$D/array/slurm/logs/shard-$i.out"; exit 1; }
done
echo "slurm: array job $ARRAY (4 tasks) and merge job $MERGE done in $(python3 -c "print(f'{$t1-$t0:.1f}')") s (submission to merged results)"

compare() { # merged dir, reference dir: rows equal without wall_time_s
  python3 - "$1/results.csv" "$2/results.csv" <<'PY'
import csv, sys
def rows(p):
    r = list(csv.reader(open(p, newline="")))
    w = r[0].index("wall_time_s")
    return r[0], sorted(tuple(v for k, v in enumerate(x) if k != w) for x in r[1:])
(ha, a), (hb, b) = rows(sys.argv[1]), rows(sys.argv[2])
assert ha == hb, (ha, hb)
assert len(a) == 8 and all(r[-2:] == ("true", "ok") for r in a), a
bad = [(x, y) for x, y in zip(a, b) if x != y]
assert a == b and not bad, bad
print(f"slurm: merged = unsharded, {len(a)} rows identical (every column but wall_time_s)")
PY
}
compare "$D/array" "$D/unsharded"
for i in 1 2 3 4; do
  n=$(($(wc -l < "$D/array/shards/$i/results.csv") - 1))
  echo "  shard $i: $n runs ($(grep -c . "$D/array/slurm/logs/shard-$i.out") log lines)"
done
[ -s "$D/array/report.html" ] && echo "slurm: merge job wrote $D/array/report.html"

echo "== slurm: re-queue a finished task: it resumes its shard (nothing redone)"
scontrol requeue "${ARRAY}_2"
# A re-queued job waits 2 minutes before it is eligible again: start it now.
scontrol update JobId="${ARRAY}_2" StartTime=now
wait_done "${ARRAY}_2"
tail -n 3 "$D/array/slurm/logs/shard-2.out"
grep -q "2 runs in this share, 2 already done, 0 run now" "$D/array/slurm/logs/shard-2.out" || { echo "slurm: the re-queued task did not resume"; exit 1; }
"$VBI" sweep merge "$D"/array/shards/{1,2,3,4} --out "$D/array"
compare "$D/array" "$D/unsharded"
echo "== slurm: done (VBI_SBATCH=$(command -v sbatch))"
