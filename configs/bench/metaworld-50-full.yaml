# Meta-World's 50 tasks from 10 demos each, one recipe for every task: all 39 observation numbers, mse.
# ilkit bench suite --config configs/bench/metaworld-50-full.yaml --json
tasks: [all]
demos: 10
policy: {head: mse, hidden: 256, depth: 3}
discrete_policy: categorical
train: {steps: 2000}
episodes: 50
metaworld_obs: full
seed: 0
out: runs/bench-metaworld-50-full
