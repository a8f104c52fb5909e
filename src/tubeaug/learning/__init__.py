"""Learning: demonstration records and datasets, tube augmentation, the visuomotor and state
policies, training, deployment (ONNX) and the imitation methods. The rounds that string them
into a job (collect, augment, train, evaluate) are workflow: :mod:`tubeaug.experiments.rounds`.

* :mod:`~tubeaug.learning.records` (Demonstration, AugmentedSamples),
  :mod:`~tubeaug.learning.store` (the transactional HDF5 store),
  :mod:`~tubeaug.learning.dataset` (the torch Dataset over store files);
* :mod:`~tubeaug.learning.augment` (tube-guided augmentation),
  :mod:`~tubeaug.learning.collect` (demonstrations and DAgger labels);
* :mod:`~tubeaug.learning.policy`, :mod:`~tubeaug.learning.normalization`,
  :mod:`~tubeaug.learning.trainer`, :mod:`~tubeaug.learning.inference` (ONNX Runtime),
  :mod:`~tubeaug.learning.agents` (policies behind the :class:`~tubeaug.agent.Agent`
  contract);
* :mod:`~tubeaug.learning.methods` (BC, DAgger, DR, VSA, SA).
"""
