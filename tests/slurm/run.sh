#!/usr/bin/env bash
# A tiny experiment on a real one-node Slurm, against the same experiment on one machine.
#
#   tests/slurm/run.sh CHRONO WORKDIR
#
# Starts munged, slurmctld and slurmd (tests/slurm/cluster.sh), submits the experiment as a
# job array with a step (--array=0-6:2: task ids 0, 2, 4, 6 = shards 0-3, one seed each),
# cancels task 2 while it trains, resubmits that task alone, and when every task is done runs
# `chrono report` on the merged directory. Every CSV of it must equal the one-machine run's
# but for the wall-clock column, and every checkpoint must be the same bytes. Stops its
# daemons by PID and removes WORKDIR's cluster state on the way out.
# Exit 0: passed; 77: skipped (the reason on stderr); anything else: failed.
set -euo pipefail
CHRONO=$(realpath "$1")
W=$(realpath -m "$2")
HERE=$(cd "$(dirname "$0")" && pwd)
ROOT=$(cd "$HERE/../.." && pwd)
skip() { echo "skipped: $*" >&2; exit 77; }
fail() { echo "FAILED: $*" >&2; exit 1; }

[ "$(id -u)" = 0 ] || skip "needs root to start slurmd"
for b in slurmctld slurmd munged sbatch squeue scancel; do
    command -v "$b" >/dev/null || skip "$b not installed (Debian: apt-get install slurmctld slurmd munge slurm-client)"
done
rm -rf "$W"
mkdir -p "$W"
source "$HERE/cluster.sh"
trap cluster_stop EXIT
trap 'exit 143' TERM
trap 'exit 130' INT
cluster_start "$W/cluster" || skip "the Slurm daemons could not be started (see above)"
echo "slurm $(sinfo -V) up on $(hostname -s) ($(nproc) CPUs)"

# The experiment: four seeds, each shard one seed (5 runs: META and DR pre-training, three
# fine-tunings). Pre-training is long enough that the cancel lands mid-run.
cp "$ROOT/configs/meta.toml" "$ROOT/configs/dr.toml" "$W/"
cat >"$W/tiny.toml" <<'TOML'
[experiment]
name = "slurm-tiny"
seeds = 4
test-tasks = [4]
set = ["pretrain.epochs=24", "pretrain.eval-every=4", "pretrain.checkpoint-every=1", "schedule.warmup=32", "maddpg.batch-size=16", "maddpg.hidden=8", "eval.episodes=3"]
finetune-set = ["finetune.episodes=4", "finetune.eval-every=2"]
table-steps = [0, 50, 100]
TOML

# The job script a user submits (see docs/cluster.md): chrono reads its shard from the
# array's environment; --array names the whole array, so a task resubmitted alone keeps it.
cat >"$W/job.sh" <<JOB
#!/bin/bash
#SBATCH --cpus-per-task=1
#SBATCH --output=$W/log-%A_%a.out
exec "$CHRONO" experiment --config "$W/tiny.toml" --out "$W/array" --array 0-6:2
JOB

t0=$(date +%s)
"$CHRONO" experiment --config "$W/tiny.toml" --out "$W/one" --jobs 2 2>"$W/one.log" || fail "the one-machine run: $(tail -n 3 "$W/one.log")"
echo "one machine: $(( $(date +%s) - t0 )) s"

t0=$(date +%s)
jid=$(sbatch --parsable --array=0-6:2 "$W/job.sh") || fail "sbatch"
# Task 2 is shard 1 of 4: seed 2. Cancel it once its META pre-training has saved a state.
for _ in $(seq 1 600); do
    [ -d "$W/array/pretrain/meta/s2/state" ] && break
    sleep 0.1
done
[ -d "$W/array/pretrain/meta/s2/state" ] || fail "task 2 never started training ($(squeue -h 2>&1 | head -n 3))"
scancel "${jid}_2"
for _ in $(seq 1 600); do
    squeue -h -j "${jid}_2" 2>/dev/null | grep -q . || break
    sleep 0.1
done
if [ -f "$W/array/pretrain/meta/s2/checkpoint.safetensors" ]; then
    echo "note: task 2's first run finished before the cancel reached it"
else
    [ -d "$W/array/pretrain/meta/s2/state" ] || fail "the cancelled run kept no state"
    echo "task 2 cancelled mid-run: $(ls "$W/array/pretrain/meta/s2/state" | tail -n 1) saved"
fi
if pgrep -f -- "--out $W/array/pretrain/meta/s2" >/dev/null; then fail "a run of the cancelled task is still running"; fi
jid2=$(sbatch --parsable --array=2 "$W/job.sh") || fail "resubmit"
for _ in $(seq 1 3000); do
    squeue -h 2>/dev/null | grep -q . || break
    sleep 0.1
done
squeue -h | grep -q . && fail "jobs still queued after 5 minutes: $(squeue -h)"
echo "array (with the cancel and the resubmit): $(( $(date +%s) - t0 )) s"
grep -q "resuming .*pretrain/meta/s2" "$W"/array/logs/pretrain__meta__s2.log \
    || echo "note: the resubmitted task did not need to resume (its run was not cut mid-way)"
"$CHRONO" report "$W/array" >"$W/report.log" 2>&1 || fail "chrono report: $(cat "$W/report.log")"

# Every CSV equal but the wall-clock column (train.csv, eval-task*.csv: wall_s, the 4th);
# every checkpoint the same bytes.
n=0
while IFS= read -r f; do
    rel=${f#"$W/one/"}
    [ -f "$W/array/$rel" ] || fail "$rel missing from the array's directory"
    strip() { if head -n 1 "$1" | grep -q ',wall_s,'; then cut -d, -f1-3,5- "$1"; else cat "$1"; fi; }
    cmp -s <(strip "$f") <(strip "$W/array/$rel") || fail "$rel differs: $(diff <(strip "$f") <(strip "$W/array/$rel") | head -n 4)"
    n=$((n + 1))
done < <(find "$W/one" -name '*.csv' -not -path '*/logs/*' | sort)
[ "$n" -ge 40 ] || fail "only $n CSVs compared"
m=0
while IFS= read -r f; do
    rel=${f#"$W/one/"}
    cmp -s "$f" "$W/array/$rel" || fail "checkpoint $rel differs"
    m=$((m + 1))
done < <(find "$W/one" -name checkpoint.safetensors | sort)
[ "$m" = 20 ] || fail "$m checkpoints, expected 20"
echo "passed: $n CSVs equal but wall_s, $m checkpoints identical, merged report written"
