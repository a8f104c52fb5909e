"""The closed loop: batched flight environment, disturbances, sensing noise and outcomes."""

from tubeaug.envs.disturbances import DOMAINS, NoiseConfig, WindConfig
from tubeaug.envs.flight import FlightConfig, FlightEnv, FlightState, StepResult
from tubeaug.envs.outcome import InputConstraints, Outcome, StateConstraints

__all__ = [
    "DOMAINS",
    "FlightConfig",
    "FlightEnv",
    "FlightState",
    "InputConstraints",
    "NoiseConfig",
    "Outcome",
    "StateConstraints",
    "StepResult",
    "WindConfig",
]
