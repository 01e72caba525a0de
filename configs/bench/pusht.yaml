# PushT from state (agent and block poses) and from pixels (a 48 x 48 top-down image plus the agent's position):
# mse vs diffusion vs flow from the same 100 scripted-expert demos, on this CPU's budget.
# ilkit bench visuomotor --config configs/bench/pusht.yaml --json
env: pusht
demos: 100
heads: [mse, diffusion, flow]
conditions:
  - name: state
    train: {steps: 3000, batch_size: 256}
  - name: pixels
    demo_env_kwargs: {obs: pixels, image_size: 48}
    policy: {crop: [44, 44]}
    train: {steps: 2000}
policy: {n_obs: 2, chunk: 16, execute: "receding:8", hidden: 256, depth: 3, encoder: conv, image_features: 64}
train: {steps: 3000, batch_size: 64}
episodes: 30
num_envs: 10
seed: 0
out: runs/bench-pusht
