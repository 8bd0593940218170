#!/usr/bin/env bash
# Issue 7: fine-tuning variants over one set of pre-trained checkpoints, on a validation order
# from the training split (never a test task). For each variant: a `chrono experiment` with
# --pretrained (no new pre-training) and --test-tasks VAL, then the adaptation rows of its
# tables.md (start, lowest point, dip, end, gain ± CI over seeds, seeds up, wall s per run).
#
#   scripts/issue7_ablate.sh EXPERIMENT.toml PRETRAINED_DIR VAL_TASK OUT [VARIANT...]
#   e.g. scripts/issue7_ablate.sh configs/paper.toml runs/paper10 3 runs/issue7/beta1
#
# SEEDS (default 10) pre-trained seeds are used. Variants: name=override,override,... (finetune.* keys, see crates/meta/src/finetune.rs),
# applied on top of the experiment file's own finetune-set; "paper" adds nothing (so it is the paper's fine-tuning only
# for files without a finetune-set, and its heading says which).
set -euo pipefail
bin=${CHRONO:-target/release/chrono}
exp=$1 pre=$2 val=$3 out=$4
shift 4
declare -A V=(
  [paper]=""
  [lr1e-3]="finetune.actor-lr=1e-3,finetune.critic-lr=1e-3"
  [lr3e-4]="finetune.actor-lr=3e-4,finetune.critic-lr=3e-4"
  [lr1e-4]="finetune.actor-lr=1e-4,finetune.critic-lr=1e-4"
  [decay]="finetune.lr-decay=10000"
  [lr1e-3-decay]="finetune.actor-lr=1e-3,finetune.critic-lr=1e-3,finetune.lr-decay=10000"
  [lr3e-4-decay]="finetune.actor-lr=3e-4,finetune.critic-lr=3e-4,finetune.lr-decay=10000"
  [actor1e-4-critic1e-3]="finetune.actor-lr=1e-4,finetune.critic-lr=1e-3"
  [critic-warmup]="finetune.actor-delay=2500"
  [lr1e-3-noise0.05]="finetune.actor-lr=1e-3,finetune.critic-lr=1e-3,finetune.noise-std=0.05"
  [lr1e-4-batch1024]="finetune.actor-lr=1e-4,finetune.critic-lr=1e-4,maddpg.batch-size=1024"
  [lr1e-4-team]="finetune.actor-lr=1e-4,finetune.critic-lr=1e-4,schedule.reward=team"
  [actor1e-4-critic1e-3-team]="finetune.actor-lr=1e-4,finetune.critic-lr=1e-3,schedule.reward=team"
  [actor1e-4-team]="finetune.actor-lr=1e-4,schedule.reward=team"
  [actor3e-4-critic1e-3-team]="finetune.actor-lr=3e-4,finetune.critic-lr=1e-3,schedule.reward=team"
  [actor1e-4-critic3e-3-team]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team"
  [actor3e-5-critic1e-3-team]="finetune.actor-lr=3e-5,finetune.critic-lr=1e-3,schedule.reward=team"
  [plus]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team"
  [plus-utd1]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,schedule.update-every=1"
  [plus-utd2]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,schedule.update-every=1,schedule.updates=2"
  [plus-utd4]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,schedule.update-every=1,schedule.updates=4"
  [actor3e-4-critic1e-2-team-utd1]="finetune.actor-lr=3e-4,finetune.critic-lr=1e-2,schedule.reward=team,schedule.update-every=1"
  [plus-tau1e-3]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.tau=0.001"
  [plus-tau3e-3]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.tau=0.003"
  [plus-smooth]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.target-noise=0.2"
  [plus-delay2]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.policy-delay=2"
  [plus-smooth-delay2]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.target-noise=0.2,maddpg.policy-delay=2"
  [plus-tau3e-2]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.tau=0.03"
  [plus-tau1e-1]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.tau=0.1"
  [plus-critic4x]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,schedule.update-every=1,maddpg.policy-delay=4"
  [plus-critic2x]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,schedule.update-every=2,maddpg.policy-delay=2"
  [plus-noise0.05]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.noise-std=0.05"
  [plus-noise0.02]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.noise-std=0.02"
  [plus-actor3e-4]="finetune.actor-lr=3e-4,finetune.critic-lr=3e-3,schedule.reward=team"
  [plus-actor1e-3]="finetune.actor-lr=1e-3,finetune.critic-lr=3e-3,schedule.reward=team"
  [plus-noreg]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.action-reg=0"
  [plus-actor1e-5]="finetune.actor-lr=1e-5,finetune.critic-lr=3e-3,schedule.reward=team"
  [plus-gamma0.9]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.gamma=0.9"
  [plus-gamma0.8]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,maddpg.gamma=0.8"
  [plus-noise0.2]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.noise-std=0.2"
  [plus-warmup2500]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.actor-delay=2500"
  [plus-actor1e-5-warmup2500]="finetune.actor-lr=1e-5,finetune.critic-lr=3e-3,schedule.reward=team,finetune.actor-delay=2500"
  [plus-actor1e-5-gate40x5]="finetune.actor-lr=1e-5,finetune.critic-lr=3e-3,schedule.reward=team,finetune.gate-every=40,finetune.gate-episodes=5"
  [plus-gate40x5]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.gate-every=40,finetune.gate-episodes=5"
  [plus-gate20x5]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.gate-every=20,finetune.gate-episodes=5"
  [plus-actor3e-4-gate40x5]="finetune.actor-lr=3e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.gate-every=40,finetune.gate-episodes=5"
  [plus-gate40x10]="finetune.actor-lr=1e-4,finetune.critic-lr=3e-3,schedule.reward=team,finetune.gate-every=40,finetune.gate-episodes=10"
)
variants=("$@")
# "paper" adds nothing: the experiment file's own fine-tuning, the paper's unless the file sets finetune-set.
own=$(grep -E '^finetune-set' "$exp" || true)
[ ${#variants[@]} -gt 0 ] || variants=(paper lr1e-3 lr3e-4 lr1e-4 decay lr1e-3-decay lr3e-4-decay actor1e-4-critic1e-3 critic-warmup lr1e-3-noise0.05)
for v in "${variants[@]}"; do
  [ -n "${V[$v]+x}" ] || { echo "unknown variant $v (known: ${!V[*]})" >&2; exit 2; }
  args=()
  IFS=, read -ra sets <<< "${V[$v]}"
  for s in "${sets[@]}"; do [ -n "$s" ] && args+=(--finetune-set "$s"); done
  "$bin" experiment --config "$exp" --seeds "${SEEDS:-10}" --pretrained "$pre" --test-tasks "$val" --out "$out/$v" "${args[@]}" >/dev/null 2>"$out.$v.log" \
    || { echo "$v failed: see $out.$v.log" >&2; exit 1; }
  what=${V[$v]}
  [ -n "$what" ] || what=${own:-"the paper's fine-tuning"}
  echo "### $v ($what)"
  awk '/^Adaptation:/{on=1; next} on && /^\| (META|DR|RANDOM) \|/{print} on && /^$/ && seen{exit} on && /^\|/{seen=1}' "$out/$v/tables.md"
done
