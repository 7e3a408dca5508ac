"""Benchmark runners (MET-Bench, CaT-Bench), rescoring, and reports."""
