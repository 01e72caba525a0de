# Training samples/s of every head at fixed shapes (39-dim observation, 4-dim action, 3 x 256, batch 256),
# the loader alone (target >= 1,000,000 windows/s), and time to quality on fork and Meta-World push.
# OMP_NUM_THREADS=2 ilkit bench training --config configs/bench/training.yaml --json
heads: [mse, gaussian, mdn, categorical, ar, diffusion, flow]
chunks: [1, 16]
obs_dim: 39
action_dim: 4
hidden: 256
depth: 3
batch: 256
steps: 60
warmup: 5
repeats: 2
reference: {hidden: 32, depth: 1, batch: 32, samples_per_s: 14400, what: "imitation's BC, 32 x 32 MLP, batch 32"}
loader_steps: 100000
loader_n_obs: [1, 2]
loader_batches: 300
loader_target: 1000000
quality:
  - {env: fork, head: mdn, demos: 100, chunk: 8, hidden: 256, depth: 3, success: 0.95, budgets: [250, 500, 1000, 2000, 3000], episodes: 100}
  - {env: metaworld/push-v3, head: mse, demos: 10, chunk: 1, hidden: 256, depth: 3, success: 0.95, budgets: [250, 500, 1000, 2000], episodes: 50, metaworld_obs: relative}
threads: 2
seed: 0
out: runs/bench-training
