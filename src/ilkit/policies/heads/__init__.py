"""Output heads: one file per distribution."""
