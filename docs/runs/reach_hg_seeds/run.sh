#!/usr/bin/env bash
# The reach HG-DAgger nine-seed run, one seed and sampler per bench (docs/runs/reach_hg_prereg.md).
# Runs the seeds that have no output here yet, two at a time, each in runs/hg9/SAMPLER/seedS (continued
# with --resume where that workdir is left), and copies each finished seed's --json output here as
# SAMPLER_seedS.json (SAMPLER without punctuation: uniform, balanced05).
# Usage, from the repo root: bash docs/runs/reach_hg_seeds/run.sh uniform|balanced:0.5 [SEED...]
set -euo pipefail
cd "$(dirname "$0")/../../.."
sampler=${1:?usage: run.sh uniform|balanced:0.5 [SEED...]}; shift
seeds=("$@"); [ ${#seeds[@]} -gt 0 ] || seeds=(0 1000000 2000000 3000000 4000000 5000000 6000000 7000000 8000000)
one() {
  local sampler=$1 s=$2 tag; tag=$(echo "$1" | tr -d ':.')
  local out=docs/runs/reach_hg_seeds/${tag}_seed$s.json work=runs/hg9/$tag/seed$s
  [ -s "$out" ] && return 0
  mkdir -p "runs/hg9/$tag"
  local again=(); [ -d "$work" ] && again=(--resume)
  OMP_NUM_THREADS=1 .venv/bin/ilkit bench dagger --envs metaworld/reach-v3 --policy mse --bc-demos 2 \
    --no-refine-bc --init-demos 2 --rounds 40 --per-round 1 --tau 0.2 --recover-steps 2 --rollout-steps 50 \
    --methods hg-dagger --samplers "$sampler" --train-seeds 3 \
    --seed "$s" --repeats 1 --workdir "$work" --plot "$work.png" --json "${again[@]}" \
    > "$work.json" 2> "$work.err"
  tail -1 "$work.json" | grep -q '"bench": *"dagger"' && tail -1 "$work.json" > "$out"
}
export -f one
printf '%s\n' "${seeds[@]}" | xargs -P 2 -I{} bash -c "one '$sampler' {}"
