"""Export a tubeaug dataset to the layouts of robot-learning tools: LeRobot v3.0 and robomimic.

``tubeaug.export.write.export_dataset(path, out, "lerobot")`` reads the demonstrations and the
tube-augmented sample blocks of one dataset file (:mod:`tubeaug.export.common` maps both onto
one column set) and writes them into the folder ``out`` (:mod:`tubeaug.export.lerobot`,
:mod:`tubeaug.export.robomimic`). The folder appears complete or not at all. See
``docs/data.md``, "Exporting to LeRobot and robomimic".
"""
