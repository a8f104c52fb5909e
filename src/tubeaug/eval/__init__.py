"""Evaluation: closed-loop rollouts, the paper's metrics, plots and reports."""
