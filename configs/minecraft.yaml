# Minecraft next-state questions (4-way) alone, on the embedded default: the quickstart's
# recipe with Minecraft's tasks instead of the shell game's.
#   python -m train --config configs/minecraft.yaml
# The training prompt writes each candidate as its change against the start state followed by
# its number (a move as its offset per axis); the trace writes the change the action makes and
# copies that number. Stages: build the embedded model (its tokenizer trained on Minecraft's
# formats) -> SFT warm start, up to 2,000 steps, stopped once 90% of 128 fixed training tasks
# are right with their trace -> GRPO with LoRA.
# Base, warm start and every checkpoint are judged on 500 held-out Minecraft tasks.
base: quickstart.yaml
output_dir: runs/minecraft
model: {embedded: {whole_numbers: false, skills_steps: 0}}  # as measured (docs/experiments/minecraft.md)
data:
  tasks: [{domain: minecraft}]
warm_start:
  steps: 2000
  phases: []  # the quickstart's 1..20 phase and 20-action checks are not measured here
  actions: "1..10"
  check_actions: 10
  first_steps: 0
  stop_accuracy: 0.9
  stop_on: trace
  check_every: 25
grpo:
  max_completion_length: 64  # a Minecraft trace is about 20 tokens
  actions: "10"
  beta: 0.0
eval:
  domains: [minecraft]
  sweep: []
  max_tokens: 64
  catbench: null
