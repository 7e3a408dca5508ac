# Crafting plans the simulator executes (`plan`), on the embedded default model, 2 CPU cores:
#   python -m train --config configs/plan.yaml
# Many plans reach a goal; the reward is the simulator's verdict on the plan written
# (plan_goal: reached or not; plan_executability: the share of the repaired plan the model
# wrote and that ran), not a match with one oracle answer. Stages: build the embedded model
# -> SFT warm start on the oracle's plans, 300 steps (goals of every tier, wood to iron) ->
# 150 GRPO steps with LoRA on the planning rewards, 8 prompts x 8 completions a step; about
# 5 minutes on 2 cores, evals included (docs/experiments/plan.md). Held-out: 500 (goal,
# start) pairs never trained on. The token-matched control: the same command with
# `--control sft` (into DIR/sft-control).
output_dir: runs/plan
model: {name: embedded}
data:
  tasks: [{domain: plan}]
  records: 20000
warm_start:
  steps: 300
  per_device_train_batch_size: 32
  learning_rate: 0.001
  check_every: 100
  check_size: 128
grpo:
  steps: 150
  learning_rate: 0.0003
  per_device_train_batch_size: 64  # 8 prompts x 8 completions: 32 (4 prompts) gained less
  num_generations: 8
  max_completion_length: 192  # the longest oracle plan (iron tier) is 153 tokens
  temperature: 1.0
  num_iterations: 2
  save_steps: 25
lora: {r: 16, lora_alpha: 32, target_modules: all-linear}
curriculum: {enabled: false}
rewards:
  - {name: plan_goal, weight: 1.0}
  - {name: plan_executability, weight: 1.0}
  - {name: format, weight: 0.1}
eval:
  domains: [plan]
  limit: 500
  max_tokens: 192
  batch_size: 64
