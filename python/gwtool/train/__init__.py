"""Segment-wise training (paper Table 1): run configs, presets, replay fill, the training loop, evaluation."""
