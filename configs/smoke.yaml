# A few steps of everything, for tests and a first look (minutes on 2 CPU cores).
output_dir: runs/smoke
model:
  name: embedded
  embedded: {hidden_size: 32, layers: 1, heads: 2, intermediate_size: 64, vocab_size: 512}
data:
  tasks: [{domain: shell}]
  records: 2000
warm_start: {steps: 20, per_device_train_batch_size: 16, learning_rate: 0.003, actions: "1..3"}
grpo:
  steps: 4
  learning_rate: 0.001
  per_device_train_batch_size: 8
  num_generations: 4
  max_completion_length: 48
  save_steps: 2
curriculum: {levels: ["1..2", "2..3"], window: 2}
rewards:
  - {name: correctness, weight: 1.0}
  - {name: trace, weight: 0.5}
  - {name: format, weight: 0.1}
  - {name: official_score, weight: 0.0}
eval: {domains: [shell], actions: [3], limit: 20, max_tokens: 48, batch_size: 32}
