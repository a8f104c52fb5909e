"""Experiments, above learning: the main job (``tubeaug learn``), evaluation sweeps over methods
and seeds on a process pool or Ray (``tubeaug sweep``), and their reports (``tubeaug report``).
"""
