"""Control: the output-feedback robust tube MPC expert (paper Sec. IV-B), one concept per module.

* :mod:`~tubeaug.control.config`: the expert's tuning (``ExpertConfig``);
  :mod:`~tubeaug.control.plant`: what it is told about the plant (``Plant``, ``plant_of``);
* :mod:`~tubeaug.control.lqr`, :mod:`~tubeaug.control.observer` (gain and ``Observer``),
  :mod:`~tubeaug.control.sets`, :mod:`~tubeaug.control.tube`: the offline pieces, composed once
  by :mod:`~tubeaug.control.design`; :mod:`~tubeaug.control.empirical`: the empirical tube,
  calibrated on flights of the nonlinear simulator, and the task's design with it;
* :mod:`~tubeaug.control.rtmpc`: the condensed QP on DAQP; :mod:`~tubeaug.control.reference_qp`:
  the CVXPY formulation the tests check it against;
* :mod:`~tubeaug.control.expert`: ``RTMPCExpert``, an :class:`~tubeaug.agent.Agent`;
* :mod:`~tubeaug.control.cost`: the stage cost with the expert's weights.
"""
