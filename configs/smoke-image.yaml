# A few steps on image actions, for tests (about a minute on 2 CPU cores): the embedded tiny
# VLM, shell tasks shown as text or as images, judged on both.
output_dir: runs/smoke-image
model:
  name: embedded
  embedded: {hidden_size: 32, layers: 1, heads: 2, intermediate_size: 64, vocab_size: 512, vision: true, vision_hidden_size: 16, vision_layers: 1}
data:
  tasks: [{domain: shell}]
  modalities: [text, image]
  records: 2000
warm_start: {steps: 8, per_device_train_batch_size: 8, learning_rate: 0.003, actions: "1..3", stop_accuracy: 1.0, check_every: 4, check_size: 8, check_actions: 3}
grpo:
  steps: 2
  learning_rate: 0.001
  per_device_train_batch_size: 8
  num_generations: 4
  max_completion_length: 32
  save_steps: 2
  actions: "2..3"
curriculum: {enabled: false}
rewards:
  - {name: correctness, weight: 1.0}
  - {name: trace, weight: 0.5}
  - {name: format, weight: 0.1}
eval:
  domains: [shell]
  modalities: [text, image]
  perception: true  # name each action image's action (the first 2 examples' actions)
  perception_limit: 2
  actions: [3]
  limit: 8
  max_tokens: 32
  batch_size: 8
