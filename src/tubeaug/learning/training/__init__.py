"""Supervised training: hyperparameters, the step engine, photometric jitter, TensorBoard events
and the resumable trainer."""
