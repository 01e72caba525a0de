# Meta-World push, HG-DAgger (auto gate) from 2 demos, 28 rounds of one 150-step rollout, three seeds.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/push.yaml --jobs 3 --workdir DIR --json
envs: [metaworld/push-v3]
bc_demos: [2, 5, 7, 10, 15, 20, 30, 40]
init_demos: 2
methods: [hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 3
dagger:
  rounds: 28
  per_round: 1
  rollout_steps: 150
  train_seeds: 3
  policy: {head: mse}
