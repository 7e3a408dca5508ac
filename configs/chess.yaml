# Chess (the board after a run of moves) alone, on the embedded default: the quickstart's
# recipe with chess's tasks instead of the shell game's.
#   python -m train --config configs/chess.yaml
# The training prompt writes the start board position-aligned (8 rows, rank 8 first, each its
# rank then 8 squares, `.` empty) and each move with its piece (`3. N g1 f3`); the trace copies
# move k by its number, then writes the board after it, then the last board's ranks as FEN
# pieces (`6 1p1p4/`); the answer is the official FEN, those pieces joined.
# Base, warm start and every checkpoint are judged on 200 held-out chess tasks at 10 moves and
# a sweep at 5 and 20 (100 each), by the official 64-square score.
base: quickstart.yaml
model: {embedded: {skills_steps: 0}}  # as measured, without the quickstart's skills base
output_dir: runs/chess
data:
  tasks: [{domain: chess}]
warm_start:
  steps: 1200
  phases: []  # the quickstart's 1..20 phase and 20-swap checks are not measured here
  actions: "1..10"
  check_actions: 10
  per_device_train_batch_size: 16
  check_every: 200  # a check at 10 moves writes 64 traces of about 1,000 tokens
  check_size: 64
grpo:
  steps: 10
  actions: "1..10"
  save_steps: 10
  max_completion_length: 1100  # a chess trace at 10 moves is up to about 1,030 tokens
eval:
  domains: [chess]
  on_start: false  # the untrained model writes no valid FEN (0.000); its evals cost 7 minutes
  limit: 200
  sweep: [5, 20]
  catbench: null
