# Total cost against horizon on Track, BC and DAgger at matched expert labels, with fitted exponents.
# ilkit bench compounding --config configs/bench/compounding.yaml --json
horizons: [25, 50, 100, 200, 400]
episodes: 16
init_demos: 4
rounds: 3
per_round: 4
steps: 1000
hidden: 64
depth: 2
beta: "exponential:0.5"
eval_episodes: 16
noise: 0.3
seeds: 4
seed: 0
