"""Learning, in five sub-packages that import one another downwards only
(``data`` < ``networks`` < ``training``, ``deployment`` < ``imitation``):

* :mod:`~tubeaug.learning.data`: demonstration and tube-sample records, the HDF5 store, the
  torch dataset over store files, the normalisation statistics;
* :mod:`~tubeaug.learning.networks`: the visuomotor and state-input policies, their image
  layers and checkpoints;
* :mod:`~tubeaug.learning.training`: hyperparameters, the step engine, photometric jitter,
  TensorBoard events and the resumable trainer;
* :mod:`~tubeaug.learning.deployment`: ONNX export, batch-1 runners and the agents flying them;
* :mod:`~tubeaug.learning.imitation`: the methods (imitation part + robustifier part),
  collecting demonstrations and tube-guided augmentation.

The rounds that string them into a job (collect, augment, train, evaluate) are workflow:
:mod:`tubeaug.experiments.rounds`.
"""
