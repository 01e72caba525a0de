# Every head on fork (continuous) and fork-discrete (categorical), one budget for all.
# ilkit bench multimodal --config configs/bench/multimodal.yaml --json
demos: 100
steps: 3000
batch_size: 256
chunk: 8
execute: open-loop
hidden: 256
depth: 3
episodes: 100
seed: 0
