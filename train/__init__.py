"""GRPO + LoRA post-training for entity-state tracking (`python -m train`)."""
