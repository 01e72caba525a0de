# Meta-World reach, plain DAgger with novelty queries and an exponential beta, one 50-step rollout a
# round, nine independent seeds; BC on a grid of demo counts.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/reach-dagger.yaml --jobs 2 --workdir DIR --json
envs: [metaworld/reach-v3]
bc_demos: [2, 5, 10, 15, 20, 25, 30, 35, 40]
init_demos: 2
methods: [dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 9
dagger:
  rounds: 40
  per_round: 1
  rollout_steps: 50
  beta: "exponential:0.5"
  train_seeds: 3
  policy: {head: mse}
  gate: {tau: 0.1}  # HG-DAgger's; plain DAgger's runs do not read it
  query: {kind: novelty, threshold: 2.0}
