# Success against sampling steps: flow and diffusion trained once per env and evaluated at 1/2/4/10 steps,
# and the flow policy reflow-distilled into a student evaluated at 1/2/4 steps.
# OMP_NUM_THREADS=1 ilkit bench steps --config configs/bench/steps.yaml --json
cases:
  - {env: fork, demos: 100}
  - env: metaworld/push-v3
    demos: 10
    metaworld_obs: relative
    policy: {chunk: 1, execute: open-loop}
    train: {steps: 2000}
    reflow: {pairs: 16}
    episodes: 50
heads: [flow, diffusion]
steps: [1, 2, 4, 10]
reflow_steps: [1, 2, 4]
policy: {chunk: 16, hidden: 128, depth: 2, execute: "receding:8"}
train: {steps: 3000}
reflow: {teacher_steps: 20, pairs: 4, student_steps: 1, train: {steps: 1000, lr: 0.0003, warmup_steps: 50}}
episodes: 100
num_envs: 16
seed: 0
out: runs/bench-steps
