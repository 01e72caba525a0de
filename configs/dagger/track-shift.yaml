# DAgger on Track where BC leaves its demos' support: 4 demos driven without noise, rollouts and evaluation
# with actuation noise (std 0.3) over 400 steps. Each round logs out_of_support_fraction against its data.
# ilkit collect track --episodes 4 --out data/track-clean --env-kwargs horizon=400
# ilkit dagger --config configs/dagger/track-shift.yaml --out runs/track-shift --json
env: track
data: data/track-clean
rounds: 4
per_round: 4
beta: "exponential:0.5"
eval_episodes: 16
env_kwargs: {noise: 0.3, horizon: 400}
policy: {head: mse, hidden: 64, depth: 2}
train: {steps: 1000}
