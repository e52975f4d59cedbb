"""Experiments: configuration, the host training loop, run directories, evaluation."""
