# BC against the scripted expert from 10 demos per task, the relative observation (offsets only).
# ilkit bench suite --config configs/bench/suite-relative.yaml --json
tasks: [metaworld/reach-v3, metaworld/push-v3, metaworld/door-open-v3, metaworld/drawer-close-v3, metaworld/button-press-v3, lunarlander]
demos: 10
policy: {head: mse, hidden: 256, depth: 3}
discrete_policy: categorical
train: {steps: 2000}
episodes: 50
metaworld_obs: relative
seed: 0
