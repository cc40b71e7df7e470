"""Evaluation of RS correction (paper §4): metrics and tables, reference methods, the test-time
pipeline, checkpoint loading, WHU-style generalisation and figures.

- ``metrics``: EPE / Ratio definitions, ``metrics.json`` keys, the Table 2 layout.
- ``references``: gyro integration (rotation-only row poses from the row gyroscope).
- ``pipeline``: one processed sequence through depth + pose networks and references, scored.
- ``checkpoints``: a LightningModule rebuilt from its run's saved config, weights-only loading.
- ``runner``: ``python -m src.eval`` (tables, images, odometry check, DSO export).
- ``whu`` / ``generalization``: WHU-style sequences in the processed layout; paper §4.4.
- ``figures``: ablation bar chart, Fig. 8 edge overlays.
"""
