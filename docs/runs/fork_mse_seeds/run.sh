#!/usr/bin/env bash
# The fork plain DAgger nine-seed run with `mse` (docs/runs/fork_mse_prereg.md), one seed per bench.
# Runs the seeds that have no output here yet, two at a time, each in runs/fork9/seedS (continued
# with --resume where that workdir is left), and copies each finished seed's --json output here as seedS.json.
# Usage, from the repo root: bash docs/runs/fork_mse_seeds/run.sh [SEED...]
set -euo pipefail
cd "$(dirname "$0")/../../.."
seeds=("$@"); [ ${#seeds[@]} -gt 0 ] || seeds=(0 1000000 2000000 3000000 4000000 5000000 6000000 7000000 8000000)
one() {
  local s=$1 out=docs/runs/fork_mse_seeds/seed$1.json work=runs/fork9/seed$1
  [ -s "$out" ] && return 0
  mkdir -p runs/fork9
  local again=(); [ -d "$work" ] && again=(--resume)
  OMP_NUM_THREADS=1 .venv/bin/ilkit bench dagger --envs fork --policy mse --bc-demos 5,8,10,12,15,17,20,40,80 \
    --no-refine-bc --init-demos 5 --per-round 1 --rounds 12 --methods dagger \
    --samplers uniform,balanced:0.5 --seed "$s" --repeats 1 --workdir "$work" --plot "$work.png" --json "${again[@]}" \
    > "$work.json" 2> "$work.err"
  tail -1 "$work.json" | grep -q '"bench": *"dagger"' && tail -1 "$work.json" > "$out"
}
export -f one
printf '%s\n' "${seeds[@]}" | xargs -P 2 -I{} bash -c "one {}"
