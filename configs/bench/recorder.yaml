# The recorder window's rates under keyboard teleop, per env and render size (run it under xvfb-run or a desktop).
# xvfb-run -a ilkit bench recorder --config configs/bench/recorder.yaml --json
envs: [fork, lunarlander, metaworld/push-v3]
sizes: {metaworld/push-v3: [96, 128, 160, 224]}
seconds: 10
