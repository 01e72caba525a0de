# Meta-World's 50 tasks from 10 demos each, one recipe for every task: the relative observation, an
# expressive head (flow matching, 10 Euler steps a decision); otherwise metaworld-50.yaml's recipe.
# ilkit bench suite --config configs/bench/metaworld-50-flow.yaml --json
tasks: [all]
demos: 10
policy: {head: flow, hidden: 256, depth: 3}
discrete_policy: categorical
train: {steps: 2000}
episodes: 50
metaworld_obs: relative
seed: 0
out: runs/bench-metaworld-50-flow
