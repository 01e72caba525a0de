# LunarLander (categorical head) from one demo: HG-DAgger with the regret gate and plain DAgger with
# novelty queries, nine independent seeds, three training seeds per point.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/lunarlander.yaml --jobs 3 --workdir DIR --json
envs: [lunarlander]
bc_demos: [2, 5, 6, 7, 8, 10]
init_demos: 1
methods: [dagger, hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 9
dagger:
  rounds: 30
  per_round: 1
  rollout_steps: 300
  train_seeds: 3
  policy: {head: categorical}
  gate: {deviation: regret, tau: 0.05, recover_steps: 2}
  query: {kind: novelty, threshold: 0.5}
