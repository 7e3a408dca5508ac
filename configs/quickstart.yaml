# The main job on the embedded default model, sized for 2 CPU cores (`make quickstart`):
#   python -m train --config configs/quickstart.yaml
# The domains the embedded model learns within the budget: today the shell game (the others
# train together in all-domains.yaml). Stages: build the embedded model (its tokenizer keeps
# numbers whole, so every line number up to 30 is one token) and pretrain it on generic
# synthetic skills, no domain data (numbered recall, copying, counting) -> SFT warm start on
# state traces, 300 steps on 1..3 actions, 300 on 1..10, then 1..20, stopped once 90% of 128
# fixed training tasks at 20 actions are written with every trace line right -> GRPO with
# LoRA on 1..20 actions, held near the warm start by a KL penalty.
# Base, warm start and every checkpoint are judged on held-out test examples at 10 actions, a
# length sweep (5 and 20) and a balanced CaT-Bench subset. The compute-matched control: the
# same command with `--control sft` (into DIR/sft-control).
output_dir: runs/quickstart
model:
  name: embedded
  embedded:
    whole_numbers: true  # line 10's number is one token
    skills_steps: 1500  # from this base 20 swaps are learned (docs: shell-lengths.md)
data:
  tasks: [{domain: shell}]
  records: 20000
warm_start:
  steps: 1400
  first_steps: 300
  first_actions: "1..3"
  phases: [{steps: 300, actions: "1..10"}]
  per_device_train_batch_size: 32
  learning_rate: 0.001
  actions: "1..20"
  stop_accuracy: 0.9
  stop_on: trace
  check_every: 100
  check_size: 128
  check_actions: 20
grpo:
  steps: 60
  learning_rate: 0.0003
  beta: 0.04  # KL towards the warm start: GRPO no worse than it (docs: shell-lengths.md)
  per_device_train_batch_size: 64
  num_generations: 8
  max_completion_length: 300  # a shell trace at 20 swaps is 286 tokens
  temperature: 1.0
  num_iterations: 2
  save_steps: 20
  actions: "1..20"  # on 10 swaps alone GRPO loses 5-swap accuracy (docs: shell-lengths.md)
lora: {r: 16, lora_alpha: 32, target_modules: all-linear}
curriculum: {enabled: false}
rewards:
  - {name: correctness, weight: 1.0}
  - {name: trace, weight: 1.0}
  - {name: format, weight: 0.1}
  - {name: official_score, weight: 0.0}
eval:
  domains: [shell]
  actions: [10]
  sweep: [5, 20]
  limit: 500
  sweep_limit: 100
  max_tokens: 300  # each task gets at least 1.25x its longest oracle trace
  batch_size: 64
  catbench: {questions: auto, setting: A, subset: 200}
