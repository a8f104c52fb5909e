"""The task and its Gymnasium environments.

* :mod:`~tubeaug.envs.task`: ``TaskConfig`` and ``Task`` — the reference, the flight
  environment, the expert's design, the reference windows and the stage cost, built once;
* :mod:`~tubeaug.envs.gym_env`, :mod:`~tubeaug.envs.vector_env`: the Gymnasium environments
  (``import tubeaug.envs.registration`` registers ``tubeaug/QuadrotorFigureEight-v0``).

The simulator and the agent contract they wrap are one layer below, in :mod:`tubeaug.sim`.
"""
