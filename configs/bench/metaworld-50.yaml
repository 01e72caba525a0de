# Meta-World's 50 tasks from 10 demos each, one recipe for every task: the relative observation, mse
# (suite-relative.yaml's recipe). Resumable: rerun the same command after a kill.
# ilkit bench suite --config configs/bench/metaworld-50.yaml --json   (--group easy|medium|hard|very-hard for a part)
tasks: [all]
demos: 10
policy: {head: mse, hidden: 256, depth: 3}
discrete_policy: categorical
train: {steps: 2000}
episodes: 50
metaworld_obs: relative
seed: 0
out: runs/bench-metaworld-50
