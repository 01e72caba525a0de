# One head on 10 and 50 demos from each interface (synthetic operators through the recorder), against the expert.
# ilkit bench interfaces --config configs/bench/interfaces.yaml --json
envs: [fork, metaworld/push-v3]
interfaces: [scripted, keyboard, gamepad, mouse, kinesthetic, puppet]
demos: [10, 50]
policy: {head: mdn, hidden: 256, depth: 3}
train: {steps: 2000}
metaworld_obs: relative
episodes: 50
seed: 0
