"""The one scoring core: answer parsers, metrics and TRL reward functions (no model code)."""
