"""Benchmarks: each module exposes ``run(**opts) -> dict`` of JSON-serialisable numbers."""
