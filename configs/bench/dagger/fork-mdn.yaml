# Fork with the mdn head: BC on a grid of demo counts, DAgger and HG-DAgger (auto gate) from 5 demos,
# uniform and balanced:0.5 samplers, three independent seeds. The runs' own settings sit under dagger.
# OMP_NUM_THREADS=1 ilkit bench dagger --config configs/bench/dagger/fork-mdn.yaml --jobs 2 --json
envs: [fork]
bc_demos: [5, 10, 20, 40, 80]
init_demos: 5
methods: [dagger, hg-dagger]
samplers: [uniform, "balanced:0.5"]
seed: 0
repeats: 3
dagger:
  rounds: 4
  per_round: 5
  eval_episodes: 40
  policy: {head: mdn, hidden: 128, depth: 2}
  train: {steps: 1500}
  gate: {tau: 0.3, recover_steps: 5}
