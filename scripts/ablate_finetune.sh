#!/usr/bin/env bash
# Issue 7 pilot: fine-tuning variants of the META checkpoints of runs/paper, on training task 3
# (a validation order: never the test tasks 4, 5). Prints variant, seed, return at 0 steps, the
# worst point, and at 10,000 steps. Usage: scripts/ablate_finetune.sh [BIN] [OUT]
set -euo pipefail
bin=${1:-target/release/chrono}
out=${2:-runs/ablate-finetune}
mkdir -p "$out"
declare -A variants=(
  [baseline]=""
  [lr1e-3]="--set maddpg.actor-lr=1e-3 --set maddpg.critic-lr=1e-3"
  [keep-adam]="--set finetune.reset-optimizer=false"
  [warmup5000]="--set schedule.warmup=5000"
  [noise0.05]="--set maddpg.noise.std-start=0.05 --set maddpg.noise.std-end=0.05"
  [actor-lr1e-4]="--set maddpg.actor-lr=1e-4"
  [lr3e-4]="--set maddpg.actor-lr=3e-4 --set maddpg.critic-lr=3e-4"
  [lr1e-4]="--set maddpg.actor-lr=1e-4 --set maddpg.critic-lr=1e-4"
  [actor1e-4-critic1e-3]="--set maddpg.actor-lr=1e-4 --set maddpg.critic-lr=1e-3"
  [critic-warmup2500]="--set schedule.actor-delay=2500"
  [critic-warmup5000]="--set schedule.actor-delay=5000"
  [critic-warmup2500-lr3e-4]="--set schedule.actor-delay=2500 --set maddpg.actor-lr=3e-4 --set maddpg.critic-lr=3e-4"
  [critic-warmup5000-lr1e-3]="--set schedule.actor-delay=5000 --set maddpg.actor-lr=1e-3 --set maddpg.critic-lr=1e-3"
)
printf 'variant\tseed\tstart\tworst\tend\n'
for v in ${VARIANTS:-baseline lr1e-3 keep-adam warmup5000 noise0.05 actor-lr1e-4 lr3e-4 lr1e-4 actor1e-4-critic1e-3 critic-warmup2500 critic-warmup5000 critic-warmup2500-lr3e-4 critic-warmup5000-lr1e-3}; do
  for s in 1 2 3 4 5; do
    d="$out/$v/s$s"
    [ -f "$d/checkpoint.safetensors" ] || { rm -rf "$d"; $bin eval --task 3 --checkpoint runs/paper/pretrain/meta/s$s/checkpoint.safetensors \
      --seed $s --out "$d" ${variants[$v]} >/dev/null 2>&1; }
    awk -F, -v v="$v" -v s="$s" 'NR==2{a=$5} NR>1{if(min==""||$5<min)min=$5; e=$5} END{printf "%s\t%s\t%.2f\t%.2f\t%.2f\n", v, s, a, min, e}' "$d/eval-task3.csv"
  done
done
