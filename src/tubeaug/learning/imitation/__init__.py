"""Imitation: the methods (an imitation part and a robustifier part), collecting demonstrations and
tube-guided augmentation."""
