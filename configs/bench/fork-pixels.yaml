# The fork's multimodal lesson from pixels: every head sees a 48 x 22 top-down image plus heading and speed.
# ilkit bench visuomotor --config configs/bench/fork-pixels.yaml --json
env: fork
demos: 100
heads: [mse, mdn, flow]
conditions:
  - {name: pixels, demo_env_kwargs: {obs: pixels, image_size: 48}}
policy: {chunk: 8, execute: open-loop, hidden: 128, depth: 2, encoder: conv, image_features: 32}
train: {steps: 4000, batch_size: 64}
episodes: 100
num_envs: 10
seed: 0
out: runs/bench-fork-pixels
