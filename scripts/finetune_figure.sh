#!/usr/bin/env bash
# Issue 7 figures: META, DR and RANDOM with the paper's fine-tuning vs chrono's ("plus") on the
# test tasks (all seeds of each run directory). Usage: scripts/issue7_figures.sh PAPER_DIR PLUS_DIR TASK NAME [BIN]
# e.g. scripts/issue7_figures.sh runs/paper10 runs/issue7/test-beta1 4 issue7-beta1-task4
# NO_RANDOM=1 leaves RANDOM out (and adds -zoom to the name), so META and DR get the y range.
set -euo pipefail
paper=$1 plus=$2 task=$3 name=$4 bin=${5:-target/release/chrono}
csvs() { ls "$1"/finetune/"$2"/task"$task"/s*/eval-task"$task".csv | paste -sd, -; }
random=()
if [ -z "${NO_RANDOM:-}" ]; then
  random=("RANDOM, paper's=$(csvs "$paper" random)" "RANDOM, plus=$(csvs "$plus" random)")
else
  name=$name-zoom
fi
seeds=$(ls -d "$plus"/finetune/meta/task"$task"/s* | wc -l)
for ext in svg png; do
  "$bin" plot --title "$name: fine-tuning on task $task ($seeds seeds, mean and 95% CI)" --out "docs/figures/$name.$ext" \
    "META, paper's fine-tuning=$(csvs "$paper" meta)" "META, plus=$(csvs "$plus" meta)" \
    "DR, paper's=$(csvs "$paper" dr)" "DR, plus=$(csvs "$plus" dr)" "${random[@]}"
done
