"""The closed loop below every agent: the batched flight simulator with its disturbances, sensing
noise and outcomes, and the rollout that flies agents in it.

The contract (:mod:`tubeaug.agent`, below this package and :mod:`tubeaug.control`): an
:class:`~tubeaug.agent.Agent` has ``reset(obs)`` and ``act(obs) -> u``, where ``obs`` is an
:class:`~tubeaug.agent.Observation`; the expert, the learned policies and the labelling agent of
DAgger all implement it, and :func:`~tubeaug.sim.loop.rollout` flies one agent per episode,
batched.
"""
