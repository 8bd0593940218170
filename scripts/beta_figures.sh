#!/usr/bin/env bash
# Figure 9 of the paper (the beta study): META's and DR's pre-training curves, one figure per
# beta, from finished experiment directories: RUNS/paper (configs/paper.toml, beta 1) and
# RUNS/paper-beta1.5, -beta2.0, -beta3.0 (experiments/paper-beta*.toml, each run with its default
# --out). Writes OUT/beta$b-pretraining.svg and .png; a beta without finished runs is skipped.
#
#   scripts/beta_figures.sh [RUNS] [OUT]     (defaults: runs, docs/figures/beta-study)
#   CHRONO=path/to/chrono scripts/beta_figures.sh ...   (default: target/release/chrono)
#
# Cited by docs/experiments/how-does-beta-change-the-results.md.
set -euo pipefail
bin=${CHRONO:-target/release/chrono}
runs=${1:-runs}
out=${2:-docs/figures/beta-study}
mkdir -p "$out"
for b in 1.0 1.5 2.0 3.0; do
  dir=$runs/paper-beta$b; [ "$b" = "1.0" ] && dir=$runs/paper
  # finished runs only (a run is finished when its checkpoint exists)
  meta=$(ls "$dir"/pretrain/meta/s*/checkpoint.safetensors 2>/dev/null | sed 's/checkpoint.safetensors$/train.csv/' | paste -sd, - || true)
  dr=$(ls "$dir"/pretrain/dr/s*/checkpoint.safetensors 2>/dev/null | sed 's/checkpoint.safetensors$/train.csv/' | paste -sd, - || true)
  [ -n "$meta" ] && [ -n "$dr" ] || { echo "skip beta $b: no finished runs in $dir"; continue; }
  for ext in svg png; do
    "$bin" plot "META=$meta" "DR=$dr" --x first --title "Figure 9: pre-training, beta = $b" --out "$out/beta$b-pretraining.$ext"
  done
  echo "beta $b: $out/beta$b-pretraining.svg, .png"
done
