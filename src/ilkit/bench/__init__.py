"""Benchmarks behind ``ilkit bench``: each returns rows and prints a table or one JSON line last."""
