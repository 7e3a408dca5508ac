"""Shared plumbing every package may import: errors, config coercion, the one-line argument
parser and atomic writes. It imports no other project package."""
