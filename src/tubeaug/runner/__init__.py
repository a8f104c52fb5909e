"""The job grid (lock, protocol check, resume, failures) and its backends (local pool or Ray)."""
