"""Benchmarks behind ``ilkit bench``: each returns rows and the text table it prints."""
