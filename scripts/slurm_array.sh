#!/bin/bash
# The paper's protocol as a Slurm job array: one shard per array task, all writing into one shared
# experiment directory (docs/cluster.md). Shards are whole seeds (a seed's pre-trainings and their
# fine-tunings), so no shard waits for another. chrono reads its shard from the array's
# environment (the task's position among the array's task ids, so --array=0-4, 1-9:2 and 0,3,7
# all work) and its number of parallel runs from SLURM_CPUS_PER_TASK.
#
#   cargo build --release                                   # once, on the shared file system
#   jid=$(sbatch --parsable scripts/slurm_array.sh)         # 5 array tasks = 5 seeds in parallel
#   sbatch --dependency=afterok:$jid --wrap "target/release/chrono report runs/paper"
#
# A task that was cancelled, preempted or failed is resubmitted alone (sbatch --array=3
# scripts/slurm_array.sh): ARRAY below names the whole array, so it keeps its shard; its
# finished runs are skipped and a stopped run resumes from its saved state, exactly. Keep
# ARRAY equal to the --array line. Extra arguments go to `chrono experiment` (`--plan` lists the
# task's runs without running them); CHRONO=path/to/chrono overrides the binary.
#SBATCH --job-name=chrono-paper
#SBATCH --array=0-4
#SBATCH --cpus-per-task=2
#SBATCH --mem=4G
#SBATCH --time=00:30:00
#SBATCH --output=chrono-paper-%A_%a.out
set -euo pipefail
ARRAY=0-4
cd "${SLURM_SUBMIT_DIR:-.}"
exec "${CHRONO:-target/release/chrono}" experiment --config configs/paper.toml --out runs/paper --array "$ARRAY" "$@"
