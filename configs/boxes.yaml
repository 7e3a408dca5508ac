# Boxes (what one box holds after a run of operations) alone, on the embedded default: the
# quickstart's recipe with boxes' tasks instead of the shell game's.
#   python -m train --config configs/boxes.yaml
# The training prompt asks its question first and writes each value right after its key
# (`Box 3: nail tie`; an operation with its objects first, `nail: Box 0 to Box 4`). The trace
# copies the asked box's start (line 0), then for each operation k copies it by its number,
# writes what it did to the asked box (`+ nail`, `- nail`, `=`) and the box after it.
# Base, warm start and every checkpoint are judged on 200 held-out boxes tasks at 10
# operations and a sweep at 5 and 20 (100 each).
base: quickstart.yaml
model: {embedded: {skills_steps: 0}}  # as measured, without the quickstart's skills base
output_dir: runs/boxes
data:
  tasks: [{domain: boxes}]
warm_start:
  steps: 1200
  phases: []  # the quickstart's 1..20 phase and 20-swap checks are not measured here
  actions: "1..10"
  check_actions: 10
  check_every: 50
grpo:
  steps: 40
  actions: "1..10"
  save_steps: 20
  max_completion_length: 256  # a boxes trace at 10 operations is about 220 tokens
eval:
  domains: [boxes]
  limit: 200
  sweep: [5, 20]
  catbench: null
