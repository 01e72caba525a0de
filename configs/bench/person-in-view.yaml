# Kinesthetic demos with the demonstrator's hand and arm in the camera image, evaluated with no hand in view,
# against clean demos; the mitigation masks the hand-and-arm region (where the hand holds the car) in the
# demos and in evaluation alike.
# ilkit bench visuomotor --config configs/bench/person-in-view.yaml --json
env: fork
demos: 100
heads: [flow]
conditions:
  - {name: clean, demo_env_kwargs: {obs: pixels, image_size: 48}}
  - name: hand
    demo_env_kwargs: {obs: pixels, image_size: 48, person: hand}
    eval_env_kwargs: {obs: pixels, image_size: 48}
  - {name: hand-masked, demo_env_kwargs: {obs: pixels, image_size: 48, person: mask}}
policy: {chunk: 8, execute: open-loop, hidden: 128, depth: 2, encoder: conv, image_features: 32}
train: {steps: 4000, batch_size: 64}
episodes: 100
num_envs: 10
seed: 0
out: runs/bench-person-in-view
