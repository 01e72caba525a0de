# The main job on the built-in Fork env: 100 expert demos -> MSE and MDN (8-step chunks, open loop)
# -> both and the expert on the same 100 seeded episodes.
# ilkit demo --config configs/demo.yaml   (bash scripts/demo.sh runs this)
demos: 100
steps: 3000
episodes: 100
seed: 0
