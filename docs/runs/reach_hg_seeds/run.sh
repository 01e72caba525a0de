#!/usr/bin/env bash
# The reach HG-DAgger nine-seed run, one seed and sampler per bench (docs/runs/reach_hg_prereg.md).
# Runs the seeds that have no output here yet, two at a time, each in runs/hg9/SAMPLER/seedS (continued
# with --resume where that workdir is left), and copies each finished seed's --json output here as
# SAMPLER_seedS.json (SAMPLER without punctuation: uniform, balanced05).
# ROUNDS=60 extends an UNDECIDED sampler's seeds to 60 rounds (the prereg's extension): the same
# workdirs, continued with --resume, and the outputs kept beside the 40-round ones as SAMPLER_r60_seedS.json.
# Usage, from the repo root: [ROUNDS=60] bash docs/runs/reach_hg_seeds/run.sh uniform|balanced:0.5 [SEED...]
set -euo pipefail
cd "$(dirname "$0")/../../.."
sampler=${1:?usage: run.sh uniform|balanced:0.5 [SEED...]}; shift
rounds=${ROUNDS:-40}; export rounds
seeds=("$@"); [ ${#seeds[@]} -gt 0 ] || seeds=(0 1000000 2000000 3000000 4000000 5000000 6000000 7000000 8000000)
one() {
  local sampler=$1 s=$2 tag; tag=$(echo "$1" | tr -d ':.')
  local name=${tag}; [ "$rounds" = 40 ] || name=${tag}_r$rounds
  local out=docs/runs/reach_hg_seeds/${name}_seed$s.json work=runs/hg9/$tag/seed$s log=runs/hg9/$name/seed$s
  [ -s "$out" ] && return 0
  mkdir -p "runs/hg9/$tag" "runs/hg9/$name"
  local again=(); [ -d "$work" ] && again=(--resume)
  OMP_NUM_THREADS=1 .venv/bin/ilkit bench dagger --envs metaworld/reach-v3 --policy mse --bc-demos 2 \
    --no-refine-bc --init-demos 2 --rounds "$rounds" --per-round 1 --tau 0.2 --recover-steps 2 --rollout-steps 50 \
    --methods hg-dagger --samplers "$sampler" --train-seeds 3 \
    --seed "$s" --repeats 1 --workdir "$work" --plot "$log.png" --json "${again[@]}" \
    > "$log.json" 2> "$log.err"
  tail -1 "$log.json" | grep -q '"bench": *"dagger"' && tail -1 "$log.json" > "$out"
}
export -f one
printf '%s\n' "${seeds[@]}" | xargs -P 2 -I{} bash -c "one '$sampler' {}"
