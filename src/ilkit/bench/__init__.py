"""Benchmarks behind ``ilkit bench``: each returns rows, prints a table, and states its targets."""
