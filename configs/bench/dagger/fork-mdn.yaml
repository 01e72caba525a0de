# Fork with the mdn head: BC on a grid of demo counts, DAgger and HG-DAgger (auto gate) from 5 demos,
# uniform and balanced:0.5 samplers, three independent seeds.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/fork-mdn.yaml --jobs 2 --json
envs: [fork]
policy: mdn
bc_demos: [5, 10, 20, 40, 80]
init_demos: 5
rounds: 4
per_round: 5
steps: 1500
hidden: 128
depth: 2
eval_episodes: 40
tau: 0.3
recover_steps: 5
methods: [dagger, hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 3
