"""Benchmark scripts that regenerate the paper's tables and figures (results under benchmarks/results/)."""
