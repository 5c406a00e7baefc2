"""hqpbench: reproducible experiments for prioritized whole-body control."""

__version__ = "0.1.0"
