# Chunk length x executor on Fork with and without the perturbation, one policy per chunk length.
# ilkit bench chunking --config configs/bench/chunking.yaml --json
envs: [fork]
policy: mdn
perturb: [0, 1]
chunks: [1, 4, 8, 16]
executors: [open-loop, "receding:1", "receding:k/2", "temporal:0.01", "blend:k/2"]
demos: 100
steps: 2000
hidden: 128
depth: 2
episodes: 100
seed: 0
