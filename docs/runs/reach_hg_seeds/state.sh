#!/usr/bin/env bash
# Keeps what `--resume` needs to continue a seed's run after its last finished round (to finish it, or
# to extend it: docs/runs/reach_hg_prereg.md extends an UNDECIDED sampler from 40 rounds to 60),
# because checkouts do not always survive between sessions.
#   bash docs/runs/reach_hg_seeds/state.sh pack TAG SEED     runs/hg9/TAG/seedSEED -> state/TAG_seedSEED.tgz
#     (stop the seed's bench first: a round in progress is left out, and rerun on resume)
#   bash docs/runs/reach_hg_seeds/state.sh unpack TAG SEED   the reverse (where the workdir is missing)
# Kept: bench.json, the BC demos and cached BC rows, the starting demos, the run's config, buffers and
# round log, and the last round's driving policy (the next round's rollouts use it). Left out: the
# other rounds' policies, the other training seeds' policies, plots. The run's config names its
# starting demos by absolute path, so unpack where the checkout was (/work/main).
set -euo pipefail
cd "$(dirname "$0")/../../.."
what=${1:?usage: state.sh pack|unpack TAG SEED} tag=${2:?TAG} s=${3:?SEED}
work=runs/hg9/$tag/seed$s box=docs/runs/reach_hg_seeds/state/${tag}_seed$s.tgz
case $what in
  pack)
    env=$(cd "$work" && ls -d */ | head -1); env=${env%/}
    run=$(cd "$work/$env" && ls -d hg-dagger-*/ | head -1); run=${run%/}
    # the last round rounds.jsonl records as finished (a round in progress is rerun on resume)
    last=$(.venv/bin/python -c 'import sys
from ilkit.algos.dagger import DaggerRun
print(f"round_{len(DaggerRun.resume(sys.argv[1]).finished_rounds()) - 1:03d}")' "$work/$env/$run")
    mkdir -p "$(dirname "$box")"
    tar czf "$box" -C "$work" bench.json "$env/bc_rows.jsonl" "$env/demos" "$env/init" \
      "$env/$run/dagger.json" "$env/$run/corrections" "$env/$run/rollouts" "$env/$run/rounds.jsonl" \
      "$env/$run/$last/config.json" "$env/$run/$last/model.safetensors"
    echo "$box: $(du -h "$box" | cut -f1), last round $last" ;;
  unpack)
    [ -e "$work" ] && { echo "state.sh: $work exists; not overwritten"; exit 1; }
    mkdir -p "$work" && tar xzf "$box" -C "$work" && echo "$work restored from $box" ;;
  *) echo "usage: state.sh pack|unpack TAG SEED"; exit 2 ;;
esac
