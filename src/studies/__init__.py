"""Studies: the research writers above the library, each turning finished runs (or runs it
makes itself) into a results file of docs/results/ with its prose, command and commit.

- ``report``: the paper tables of finished runs (ablation + ``dashboard``, Table 1, the
  simulated Table 2, the realistic-IMU row with the estimated timing), the library of
  ``python -m src.report``.
- ``beyond_gyro``: ``beyond_gyro.md`` and ``error_budget.md``
  (``python -m src.report --beyond-gyro / --error-budget``); ``error_budget``: gyro integration's
  error split into its sources on simulated sequences.
- ``image_only``: ``image_only.md`` (``python -m src.report --image-only``), why the image-only
  methods learn nothing here: data volume, a motion prior, single-image cues.
- ``calibration_study``: ``calibration.md`` (``python -m src.calibrate study=true``), the timing
  estimate against the simulator's truth and on a real clip.

Nothing in the library imports a study; the benchmarks of ``python -m src.bench``
(``src/benchmarks/``) are their sibling layer (pyproject.toml, ``[tool.importlinter]``).
"""
