"""Benchmarks behind ``ilkit bench``: one module per benchmark; each returns rows and prints a table or one JSON line last."""
