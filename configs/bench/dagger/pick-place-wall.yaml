# Meta-World pick-place-wall, HG-DAgger (auto gate) from 2 demos, 40 rounds of two 250-step rollouts,
# nine seeds, three training seeds per point.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/pick-place-wall.yaml --jobs 3 --workdir DIR --json
envs: [metaworld/pick-place-wall-v3]
bc_demos: [2, 5, 10, 20, 40, 50, 60, 80]
init_demos: 2
methods: [hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 9
dagger:
  rounds: 40
  per_round: 2
  rollout_steps: 250
  train_seeds: 3
  policy: {head: mse}
