#!/bin/bash
# The paper's protocol as a Slurm job array: one shard per array task, all writing into one shared
# experiment directory. chrono reads SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT itself; shards
# are whole seeds (a seed's pre-trainings and their fine-tunings), so no shard waits for another.
#
#   cargo build --release                              # once, on the shared file system
#   jid=$(sbatch --parsable scripts/slurm_array.sh)    # 5 array tasks = 5 seeds in parallel
#   sbatch --dependency=afterok:$jid --wrap "target/release/chrono report runs/paper"
#
# Extra arguments go to `chrono experiment` (e.g. `sbatch scripts/slurm_array.sh --plan` lists
# each task's runs without running them); CHRONO=path/to/chrono overrides the binary
# (default target/release/chrono).
#
# A rerun of the array skips every finished run (each run is done when its checkpoint exists),
# so a preempted or failed task can simply be resubmitted.
#SBATCH --job-name=chrono-paper
#SBATCH --array=0-4
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=00:30:00
#SBATCH --output=chrono-paper-%A_%a.out
set -euo pipefail
cd "${SLURM_SUBMIT_DIR:-.}"
export RAYON_NUM_THREADS=1 CANDLE_NUM_THREADS=1
exec "${CHRONO:-target/release/chrono}" experiment --config configs/paper.toml --out runs/paper --jobs "${SLURM_CPUS_PER_TASK:-2}" "$@"

# Kubernetes: an Indexed Job with `completions: 5`, `parallelism: 5`, `completionMode: Indexed`
# sets JOB_COMPLETION_INDEX; pass the count as CHRONO_SHARDS=5 in the container's env and run the
# same command with --out on a shared volume, then `chrono report` once all pods succeeded.
