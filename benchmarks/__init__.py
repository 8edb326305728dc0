"""Benchmarks; ``baseline`` also serves the tests as an independent per-sample oracle."""
