"""Benchmarks of ``python -m src.bench target=<name>``: ``src.benchmarks.<name>.run(cfg)``."""
