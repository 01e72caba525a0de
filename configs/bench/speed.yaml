# Milliseconds per decision of every head (default sizes, 39-dim observation, 4-dim action) against this
# machine's matmul FLOP bound, the flow target row (3x512 backbone) and LeRobot's diffusion and ACT.
# ilkit bench speed --config configs/bench/speed.yaml --json
heads: [mse, gaussian, mdn, categorical, ar, diffusion, flow]
chunks: [1, 8, 16]
batches: [1, 64]
steps: [1, 2, 4, 10]
obs_dim: 39
action_dim: 4
hidden: 256
depth: 3
threads: 2
repeats: 30
row_seconds: 2.0
matmul_size: 1024
target: {head: flow, hidden: 512, depth: 3, chunk: 16, steps: 10, batch: 1, max_ms: 1.0}
ar_max_ms: 10.0
lerobot: true
lerobot_python: .venv-lerobot/bin/python
lerobot_ddim_steps: 10
lerobot_repeats: 5
