"""Evaluation of RS correction (paper §4): metrics and tables, reference methods, the test-time
pipeline, checkpoint loading, WHU-style generalisation and figures.

- ``metrics``: EPE / Ratio definitions, ``metrics.json`` keys, the Table 2 layout.
- ``references``: gyro integration (rotation-only row poses from the row gyroscope).
- ``pipeline``: one processed sequence through depth + pose networks and references, scored.
- ``checkpoints``: the one checkpoint reader (weights only) and a LightningModule rebuilt from
  its model spec (or its run's saved config).
- ``runner``: ``python -m src.eval`` (tables, images, odometry check, DSO export).
- ``generalization``: WHU-style sequences in the processed layout, paper §4.4 (``src.eval``
  with ``whu``).
- ``figures``: ablation bar chart, Fig. 8 edge overlays.
- ``labels``: run labels (method, sensors) shared by the checkpoints and the studies.

The paper tables of finished runs and the other results writers are studies, above this
package: ``src/studies/``.
"""
