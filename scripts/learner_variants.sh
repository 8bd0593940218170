#!/usr/bin/env bash
# Single-task learner variants from random weights on one order (a training order, never a test
# task): return at 400 episodes (the fine-tuning budget) and the mean of the last 4 evaluation
# rows, per seed. Two runs at a time, each `chrono train --config configs/maddpg.toml` with the
# variant's overrides.
#
#   scripts/learner_variants.sh TASK BETA EPISODES OUT VARIANT...     (SEEDS="1 2" by default)
#   VARIANT = name=key=value,key=value   (any `chrono train --set` keys; "base" = none)
#   e.g. SEEDS="1 2 3" scripts/learner_variants.sh 3 3.0 2000 runs/learners base \
#          matd3=maddpg.twin-critics=true,maddpg.target-noise=0.2,maddpg.policy-delay=2,maddpg.tau=0.001
#   CHRONO=path/to/chrono overrides the binary (default target/release/chrono).
#
# Cited by docs/experiments/single-task-learners.md.
set -euo pipefail
bin=${CHRONO:-target/release/chrono}
task=$1 beta=$2 eps=$3 out=$4
shift 4
mkdir -p "$out"
run() { # name sets seed
  local name=$1 sets=$2 seed=$3 args=()
  IFS=, read -ra kv <<< "$sets"
  for s in "${kv[@]}"; do [ -n "$s" ] && args+=(--set "$s"); done
  "$bin" train --config configs/maddpg.toml --seed "$seed" --episodes "$eps" --set "tasks.task=$task" \
    --set "env.beta=$beta" "${args[@]}" --out "$out/$name-s$seed" >/dev/null 2>"$out/$name-s$seed.log"
}
jobs=()
for v in "$@"; do
  name=${v%%=*}; sets=${v#*=}; [ "$sets" = "$v" ] && sets=""
  for seed in ${SEEDS:-1 2}; do jobs+=("$name|$sets|$seed"); done
done
i=0
for j in "${jobs[@]}"; do
  IFS='|' read -r n s seed <<< "$j"
  run "$n" "$s" "$seed" &
  i=$((i+1)); if (( i % 2 == 0 )); then wait; fi
done
wait
for v in "$@"; do
  name=${v%%=*}
  for seed in ${SEEDS:-1 2}; do
    f="$out/$name-s$seed/train.csv"
    awk -F, -v n="$name" -v s="$seed" 'NR>1{r[NR]=$5; if($1==400) at=$5; w=$4} END{m=(r[NR]+r[NR-1]+r[NR-2]+r[NR-3])/4; printf "%s seed %s: 400 ep %.2f, last-4 %.2f, wall %.0f s\n", n, s, at, m, w}' "$f"
  done
done
