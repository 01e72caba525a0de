# Inference delay x executor on Fork: one flow policy (and mse for contrast), chunk 16, replanning every 8 steps.
# ilkit bench delay --config configs/bench/delay.yaml --json
env: fork
policies: [flow, mse]
delays: [0, 2, 4, 8]
executors: [wait, skip, async, rtc]
chunk: 16
demos: 100
steps: 3000
hidden: 128
depth: 2
episodes: 100
seed: 0
