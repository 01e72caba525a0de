#!/usr/bin/env bash
# The reach nine-seed run's balanced:0.5 curve, one seed per bench (docs/runs/reach_dagger_novelty_prereg.md).
# Runs the seeds that have no output here yet, two at a time, each in runs/s33/rb/seedS (continued with
# --resume where that workdir is left), and copies each finished seed's --json output here.
# Usage, from the repo root: bash docs/runs/reach_balanced_seeds/run.sh
set -euo pipefail
cd "$(dirname "$0")/../../.."
one() {
  local s=$1 out=docs/runs/reach_balanced_seeds/seed$1.json work=runs/s33/rb/seed$1
  [ -s "$out" ] && return 0
  mkdir -p runs/s33/rb
  local again=(); [ -d "$work" ] && again=(--resume)
  OMP_NUM_THREADS=1 .venv/bin/ilkit bench dagger --envs metaworld/reach-v3 --policy mse --bc-demos 2 \
    --no-refine-bc --init-demos 2 --rounds 40 --per-round 1 --tau 0.1 --rollout-steps 50 \
    --beta exponential:0.5 --query novelty:2.0 --methods dagger --samplers balanced:0.5 --train-seeds 3 \
    --seed "$s" --repeats 1 --workdir "$work" --plot "runs/s33/rb/seed$s.png" --json "${again[@]}" \
    > "runs/s33/rb/seed$s.json" 2> "runs/s33/rb/seed$s.err"
  tail -1 "runs/s33/rb/seed$s.json" | grep -q '"bench": *"dagger"' && tail -1 "runs/s33/rb/seed$s.json" > "$out"
}
export -f one
printf '%s\n' 0 1000000 2000000 3000000 4000000 5000000 6000000 7000000 8000000 | xargs -P 2 -I{} bash -c 'one {}'
