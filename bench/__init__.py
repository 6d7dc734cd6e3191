"""Benchmarks: `python -m bench` prints a table and writes BENCHMARKS.md."""
