#!/usr/bin/env bash
# The reach HG-DAgger nine-seed run with the novelty gate (--gate-novelty 5.0), four 100-step rollouts a round (docs/runs/reach_hg_novelty_prereg.md),
# one seed per bench. Runs the seeds that have no output here yet, two at a time, each in
# runs/hgnovelty/seedS (continued with --resume where that workdir is left), and copies each finished seed's
# --json output here as uniform_seedS.json (ROUNDS=24, the prereg's extension: uniform_r24_seedS.json).
# SAMPLER=balanced:0.5 runs the prereg's second sampler instead, in runs/hgnovelty/balanced/seedS, as
# balanced_seedS.json (balanced_r24_seedS.json with ROUNDS=24).
# Usage, from the repo root: [ROUNDS=24] [SAMPLER=balanced:0.5] bash docs/runs/reach_hg_novelty_seeds/run.sh [SEED...]
set -euo pipefail
cd "$(dirname "$0")/../../.."
rounds=${ROUNDS:-16}; sampler=${SAMPLER:-uniform}; export rounds sampler
seeds=("$@"); [ ${#seeds[@]} -gt 0 ] || seeds=(0 1000000 2000000 3000000 4000000 5000000 6000000 7000000 8000000)
one() {
  local s=$1 name=${sampler%%:*} root=runs/hgnovelty
  [ "$sampler" = uniform ] || root=runs/hgnovelty/$name
  [ "$rounds" = 16 ] || name=${name}_r$rounds
  local out=docs/runs/reach_hg_novelty_seeds/${name}_seed$s.json work=$root/seed$s log=$root/${name}_seed$s
  [ -s "$out" ] && return 0
  mkdir -p "$root"
  local again=(); [ -d "$work" ] && again=(--resume)
  OMP_NUM_THREADS=1 .venv/bin/ilkit bench dagger --envs metaworld/reach-v3 --policy mse --bc-demos 2 \
    --no-refine-bc --init-demos 2 --rounds "$rounds" --per-round 4 --tau 0.2 --gate-novelty 5.0 --recover-steps 2 --rollout-steps 100 \
    --methods hg-dagger --samplers "$sampler" --train-seeds 3 \
    --seed "$s" --repeats 1 --workdir "$work" --plot "$log.png" --json "${again[@]}" \
    > "$log.json" 2> "$log.err"
  tail -1 "$log.json" | grep -q '"bench": *"dagger"' && tail -1 "$log.json" > "$out"
}
export -f one
printf '%s\n' "${seeds[@]}" | xargs -P 2 -I{} bash -c "one {}"
