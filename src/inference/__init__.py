"""Inference: the trained networks (or the gyroscope) applied to a user's own recording, which
has no ground truth (``python -m src.correct``), and the export of a trained network for other
runtimes (``python -m src.export``).

``run`` (the task of src.correct), ``stream`` (frames -> corrected frames, streamed in batches),
``backends`` (networks from a checkpoint, ONNX or TorchScript), ``outputs`` (camera, times, video,
EuRoC / DSO sequences for SLAM), ``score`` (simulated recordings only: against the simulator's
truth), ``model_export`` (the task of src.export: checkpoint -> ONNX / TorchScript, checked).
"""
