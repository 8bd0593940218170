#!/usr/bin/env bash
# Figure 9 (beta sweep): pre-training curves of META and DR for each beta, one figure per beta,
# from the experiment directories of configs/paper.toml (beta 1) and configs/paper-beta*.toml.
# Usage: scripts/figure9.sh [BIN] [OUT_DIR]
set -euo pipefail
bin=${1:-target/release/chrono}
out=${2:-docs/figures}
for b in 1.0 1.5 2.0 3.0; do
  dir=runs/paper-beta$b; [ "$b" = "1.0" ] && dir=runs/paper
  # finished runs only (a run is finished when its checkpoint exists)
  meta=$(ls $dir/pretrain/meta/s*/checkpoint.safetensors 2>/dev/null | sed 's/checkpoint.safetensors$/train.csv/' | paste -sd, - || true)
  dr=$(ls $dir/pretrain/dr/s*/checkpoint.safetensors 2>/dev/null | sed 's/checkpoint.safetensors$/train.csv/' | paste -sd, - || true)
  [ -n "$meta" ] && [ -n "$dr" ] || { echo "skip beta $b: no finished runs in $dir"; continue; }
  for ext in svg png; do
    $bin plot "META=$meta" "DR=$dr" --x first --title "Figure 9: pre-training, beta = $b" --out "$out/fig9-beta$b.$ext"
  done
done
