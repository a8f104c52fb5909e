"""The policy networks (visuomotor and state-input), their image layers and single-file
checkpoints."""
