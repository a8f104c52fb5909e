"""tubeaug: robust visuomotor quadrotor policies imitating an output-feedback robust tube MPC.

Implements Tagliabue & How, "Output Feedback Tube MPC-Guided Data Augmentation for Robust,
Efficient Sensorimotor Policy Learning" (IROS 2022).
"""

__version__ = "0.1.0"
