# Meta-World reach, HG-DAgger with the novelty gate (take over where the state is new to the learner),
# 16 rounds of four 100-step rollouts, nine independent seeds (BC's grid comes from reach-dagger.yaml).
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/reach-hg.yaml --jobs 3 --workdir DIR --json
envs: [metaworld/reach-v3]
bc_demos: [2]
init_demos: 2
methods: [hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 9
dagger:
  rounds: 16
  per_round: 4
  rollout_steps: 100
  train_seeds: 3
  policy: {head: mse}
  gate: {tau: 0.2, novelty: 5.0, recover_steps: 2}
