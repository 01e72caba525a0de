"""Benchmarks behind ``ilkit bench``: one module per benchmark."""
