# Meta-World reach, HG-DAgger with the novelty gate (take over where the state is new to the learner),
# 16 rounds of four 100-step rollouts, nine independent seeds (BC's grid comes from reach-dagger.yaml).
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/reach-hg.yaml --jobs 3 --workdir DIR --json
envs: [metaworld/reach-v3]
policy: mse
bc_demos: [2]
refine_bc: false
init_demos: 2
rounds: 16
per_round: 4
rollout_steps: 100
tau: 0.2
gate_novelty: 5.0
recover_steps: 2
train_seeds: 3
methods: [hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 9
