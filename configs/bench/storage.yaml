# Image columns: bytes on disk against frames/s loaded into training batches, per codec, on PushT's 96x96 frames.
# ilkit bench storage --config configs/bench/storage.yaml --json
episodes: 20
steps: 300
size: 96
source: pusht
codecs: [list, list-none, list-zstd3, bytes-none, bytes-snappy, bytes-lz4, bytes-zstd1, zstd, png, jpeg90, jpeg95, mp4-crf18, mp4-crf23]
batch: 64
n_obs: 2
batches: 200
repeats: 5
