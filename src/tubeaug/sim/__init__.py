"""The closed loop below every agent: the batched flight simulator with its disturbances, sensing
noise and outcomes, and the one contract between an agent and the loop.

Contract (:mod:`tubeaug.sim.loop`): an :class:`~tubeaug.sim.loop.Agent` has ``reset(obs)`` and
``act(obs) -> u``, where ``obs`` is an :class:`~tubeaug.sim.loop.Observation`; the expert, the
learned policies and the labelling agent of DAgger all implement it, and
:func:`~tubeaug.sim.loop.rollout` flies one agent per episode, batched.
"""
