#!/usr/bin/env bash
# One fine-tuning figure comparing two experiments over the same test task: META, DR and RANDOM
# fine-tuned with the paper's fine-tuning (PAPER_DIR) and with plus (PLUS_DIR), every seed of
# each, mean and 95% CI. Writes OUT_STEM.svg and OUT_STEM.png. NO_RANDOM=1 leaves RANDOM out
# (so META and DR get the y range) and appends -meta-dr to OUT_STEM.
#
#   scripts/finetune_figure.sh PAPER_DIR PLUS_DIR TASK OUT_STEM [TITLE]
#   e.g. scripts/finetune_figure.sh runs/paper10 runs/plus-beta1-test 4 \
#          docs/figures/finetuning/beta1-task4-paper-vs-plus "beta 1, task 4: the paper's fine-tuning vs plus"
#   CHRONO=path/to/chrono scripts/finetune_figure.sh ...   (default: target/release/chrono)
#
# TITLE defaults to "task TASK: the paper's fine-tuning vs plus"; the seed count and
# "(mean and 95% CI)" are appended. The figures of
# docs/experiments/which-finetuning-settings-adapt.md are drawn this way.
set -euo pipefail
if [ $# -lt 4 ] || [ $# -gt 5 ]; then
  sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 2
fi
paper=$1 plus=$2 task=$3 stem=$4
title=${5:-"task $task: the paper's fine-tuning vs plus"}
bin=${CHRONO:-target/release/chrono}
csvs() {
  local found
  found=$(ls "$1"/finetune/"$2"/task"$task"/s*/eval-task"$task".csv 2>/dev/null | paste -sd, -) || true
  [ -n "$found" ] || { echo "finetune_figure.sh: no $1/finetune/$2/task$task/s*/eval-task$task.csv" >&2; exit 2; }
  echo "$found"
}
# Simple assignments, so a missing directory stops the script (set -e) before any plot.
paper_meta=$(csvs "$paper" meta); plus_meta=$(csvs "$plus" meta)
paper_dr=$(csvs "$paper" dr); plus_dr=$(csvs "$plus" dr)
random=()
if [ -z "${NO_RANDOM:-}" ]; then
  paper_random=$(csvs "$paper" random); plus_random=$(csvs "$plus" random)
  random=("RANDOM, paper's=$paper_random" "RANDOM, plus=$plus_random")
else
  stem=$stem-meta-dr
fi
seeds=$(ls -d "$plus"/finetune/meta/task"$task"/s* | wc -l)
mkdir -p "$(dirname "$stem")"
for ext in svg png; do
  "$bin" plot --title "$title ($seeds seeds, mean and 95% CI)" --out "$stem.$ext" \
    "META, paper's fine-tuning=$paper_meta" "META, plus=$plus_meta" \
    "DR, paper's=$paper_dr" "DR, plus=$plus_dr" "${random[@]}"
done
echo "$stem.svg, $stem.png"
