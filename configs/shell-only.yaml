# The shell game alone, on the embedded default (2 CPU cores, at most 15 minutes): the
# single-domain reference.
#   accelerate launch --config_file configs/accelerate/cpu-1.yaml -m train \
#       --config configs/shell-only.yaml
# Stages: build the embedded model -> SFT warm start on shell-game traces (1..10 swaps), stopped
# as soon as the model can sometimes solve 10 swaps -> GRPO with LoRA on 10 swaps. Base, warm
# start and every checkpoint are judged on 500 held-out shell examples at 10 swaps.
output_dir: runs/shell-only
model: {name: embedded}
data:
  tasks: [{domain: shell}]
  records: 20000
warm_start:  # 300 steps on 1..3 swaps, then 1..10; stops once 50% of 128 fixed training
  # tasks at 10 swaps are right
  steps: 1400
  first_steps: 300
  first_actions: "1..3"
  per_device_train_batch_size: 32
  learning_rate: 0.001
  actions: "1..10"
  stop_accuracy: 0.5
  check_every: 25
  check_size: 128
  check_actions: 10
grpo:  # on 10 swaps only: the groups where the warm start is unsure
  steps: 60
  learning_rate: 0.0003
  per_device_train_batch_size: 64
  num_generations: 8
  max_completion_length: 160  # a trace at 10 swaps is 146 tokens
  temperature: 1.0
  num_iterations: 2
  save_steps: 20
  actions: "10"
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
  limit: 500
  max_tokens: 160
  batch_size: 64
