#!/usr/bin/env bash
# How the default update schedule was chosen (docs/implementation-details.md): MADDPG from random
# weights on task 4 for the paper's fine-tuning budget (400 episodes = 10,000 steps), 3 seeds per
# setting, beta = 1. Prints setting, seed, final eval return, updates, wall seconds.
# Usage: scripts/sweep_schedule.sh [OUT_DIR]   (needs target/release/chrono; default OUT_DIR runs/sweep-schedule)
set -euo pipefail
out=${1:-runs/sweep-schedule}
mkdir -p "$out"
bin=target/release/chrono
printf 'setting\tseed\tfinal_return\tupdates\twall_s\n'
for setting in "1 256 1024" "2 256 1024" "4 256 1024" "4 64 1024" "4 256 256" "8 1024 1024" "1 64 256"; do
  read -r every batch warm <<<"$setting"
  for seed in 1 2 3; do
    d="$out/ue${every}_b${batch}_w${warm}_s${seed}"
    [ -f "$d/checkpoint.safetensors" ] || $bin train --config configs/maddpg.toml --episodes 400 --seed "$seed" \
      --set schedule.update-every="$every" --set maddpg.batch-size="$batch" --set schedule.warmup="$warm" \
      --set train.eval-every=50 --out "$d" >/dev/null 2>&1
    tail -1 "$d/train.csv" | awk -F, -v s="update-every=$every batch=$batch warmup=$warm" -v seed="$seed" \
      '{printf "%s\t%s\t%.2f\t%s\t%s\n", s, seed, $5, $3, $4}'
  done
done
