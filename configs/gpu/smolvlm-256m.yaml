# Image actions on a real small VLM, SmolVLM-256M-Instruct (Idefics3), on one GPU (bf16):
#   accelerate launch --config_file configs/accelerate/gpu-1.yaml -m train \
#       --config configs/gpu/smolvlm-256m.yaml
# The recipe of configs/quickstart-image.yaml: shell swaps shown as MET-Bench action images,
# one per numbered line, trained on text and images together (each generation batch draws
# one), judged on both. The model and processor load with AutoModelForImageTextToText and
# AutoProcessor from the hub (or a local folder: set model.name to its path). GRPO generates
# with transformers; vLLM (use_vllm: true) also serves Idefics3 models.
output_dir: runs/gpu-smolvlm-256m
model: {name: HuggingFaceTB/SmolVLM-256M-Instruct, dtype: bfloat16}
data:
  tasks: [{domain: shell}]
  modalities: [text, image]
  records: 20000
warm_start:
  steps: 600
  per_device_train_batch_size: 16
  learning_rate: 0.00005
  actions: "1..10"
  stop_accuracy: 0.6
  check_every: 50
  check_size: 128
  check_actions: 10
  bf16: true
grpo:
  steps: 300
  learning_rate: 0.00005
  per_device_train_batch_size: 32
  num_generations: 8
  max_completion_length: 256
  temperature: 1.0
  save_steps: 50
  actions: "10"
  bf16: true
curriculum: {enabled: false}
lora: {r: 16, lora_alpha: 32, target_modules: all-linear}
rewards:
  - {name: correctness, weight: 1.0}
  - {name: trace, weight: 1.0}
  - {name: format, weight: 0.1}
  - {name: official_score, weight: 0.0}
eval:
  domains: [shell]
  modalities: [text, image]
  actions: [10]
  limit: 500
  max_tokens: 320
  batch_size: 32
