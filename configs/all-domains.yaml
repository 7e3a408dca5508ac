# Every domain trained together on the embedded default model (2 CPU cores, about 15 minutes):
#   python -m train --config configs/all-domains.yaml
# The shell game, chess, boxes, Minecraft next states and step-order questions over simulated
# crafting plans (never a CaT-Bench recipe). Within this budget only the answer formats are
# learned (docs/experiments/archive.md): the domains the main job teaches are in quickstart.yaml.
# Stages: build the embedded model -> SFT warm start on oracle traces (1..10 actions), stopped
# as soon as the model can sometimes solve 10 actions -> GRPO with LoRA on 10 actions. Base,
# warm start and every checkpoint are judged on held-out test examples of every domain, with
# a length sweep (5 and 20 actions) and a balanced CaT-Bench subset.
# The compute-matched control: the same command with `--control sft` (into DIR/sft-control).
output_dir: runs/all-domains
model: {name: embedded}
data:
  tasks:  # weights: the share of training tasks
    - {domain: shell, weight: 3.0}
    - {domain: boxes, weight: 2.0}
    - {domain: minecraft, weight: 1.5}
    - {domain: chess, weight: 1.0}
    - {domain: procedure, weight: 1.0}
  records: 20000
warm_start:  # stops once 50% of 160 fixed training tasks at 10 actions are right
  steps: 1000
  per_device_train_batch_size: 32
  learning_rate: 0.001
  actions: "1..10"
  stop_accuracy: 0.5
  check_every: 125
  check_size: 160
  check_actions: 10
  train_sampling_strategy: group_by_length  # chess traces are long: batch by length
grpo:
  steps: 80
  learning_rate: 0.0003
  per_device_train_batch_size: 64
  num_generations: 8
  max_completion_length: 1040  # a chess trace at 10 moves: up to about 1,030 tokens
  temperature: 1.0
  num_iterations: 2
  save_steps: 40
  actions: "10"
lora: {r: 16, lora_alpha: 32, target_modules: all-linear}
curriculum: {enabled: false}
rewards:
  - {name: correctness, weight: 1.0, domains: [shell, boxes, minecraft, procedure]}
  - {name: partial_credit, weight: 1.0, domains: [chess, boxes]}
  - {name: trace, weight: 1.0}
  - {name: format, weight: 0.1}
  - {name: official_score, weight: 0.0}
eval:
  domains: [shell, chess, boxes, minecraft, procedure]
  actions: [10]
  sweep: [5, 20]
  limit: 200
  limits: {shell: 500, chess: 50}
  sweep_limit: 50
  max_tokens: 160
  batch_size: 64
  catbench: {questions: auto, setting: A, subset: 200}
