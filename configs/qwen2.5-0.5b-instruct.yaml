# GRPO with LoRA on Qwen2.5-0.5B-Instruct, for a GPU user:
#   accelerate launch --config_file configs/accelerate/gpu-1.yaml -m train \
#       --config configs/qwen2.5-0.5b-instruct.yaml
# The model is loaded by id (or set name to a local path); its chat template is applied to the
# MET-Bench chain-of-thought prompts, and the checkpoints are judged with the paper's prompts.
output_dir: runs/qwen2.5-0.5b-instruct
model: {name: Qwen/Qwen2.5-0.5B-Instruct, dtype: bfloat16}
data:
  tasks:
    - {domain: shell, weight: 1.0}
    - {domain: chess, weight: 1.0}
  prompt: chain-of-thought
  records: 20000
warm_start: {enabled: false}
grpo:
  steps: 500
  learning_rate: 0.00002
  per_device_train_batch_size: 16
  gradient_accumulation_steps: 4
  num_generations: 8
  max_completion_length: 1024
  temperature: 1.0
  beta: 0.001
  save_steps: 100
  bf16: true
  gradient_checkpointing: true
  use_vllm: false  # true (with vllm installed) for much faster generation
  vllm_mode: colocate
lora: {r: 16, lora_alpha: 32, lora_dropout: 0.05, target_modules: all-linear}
curriculum:
  levels: ["1..5", "4..10", "8..15", "12..20"]
rewards:
  - {name: partial_credit, weight: 1.0}
  - {name: format, weight: 0.1}
  - {name: correctness, weight: 0.0}
  - {name: official_score, weight: 0.0}
eval:
  domains: [chess, shell]
  actions: [10]
  limit: 500
  prompt: paper
  max_tokens: 2048
  batch_size: 32
  catbench: ../shared/catbench/catbench_test_real_2840.jsonl
  catbench_setting: A+E
  catbench_max_tokens: 256
