# Meta-World from pixels, 10 demos a task, one recipe for every task: an 84 x 84 image of the fixed corner2
# camera plus the robot's proprioception (hand xyz, gripper opening), no object or goal positions; a conv
# encoder (spatial softmax), random 76 x 76 crops in training. 84 px, not 64: at 64 the goal markers of
# reach and shelf-place are a pixel or two. Ten tasks spanning the groups (all 50 do not fit a day here):
# easy 4, medium 3, hard 2, very hard 1.
# ilkit bench suite --config configs/bench/metaworld-pixels.yaml --json
tasks: [metaworld/button-press-v3, metaworld/door-open-v3, metaworld/drawer-close-v3, metaworld/reach-v3,
        metaworld/coffee-push-v3, metaworld/hammer-v3, metaworld/sweep-into-v3,
        metaworld/push-v3, metaworld/pick-place-v3,
        metaworld/shelf-place-v3]
demos: 10
policy: {head: mse, hidden: 256, depth: 3, encoder: conv, image_features: 64, crop: [76, 76]}
discrete_policy: categorical
train: {steps: 2000, batch_size: 64}
env_kwargs: {obs: pixels, image_size: 84}
episodes: 50
metaworld_obs: full
seed: 0
out: runs/bench-metaworld-pixels
