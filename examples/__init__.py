"""Runnable examples of the cognitive hierarchy (importable so that tests can reuse them)."""
