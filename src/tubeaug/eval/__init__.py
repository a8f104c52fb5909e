"""Evaluation, below learning: the paper's metrics, typed results, the expert's and a policy's
evaluation on shared seeds, and the figures of an episode (plots and videos)."""
