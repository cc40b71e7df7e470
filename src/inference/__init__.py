"""Correcting a user's own recording (no ground truth): ``python -m src.correct``.

``run`` (the task), ``pipeline`` (frames -> corrected frames), ``backends`` (networks from a
checkpoint, ONNX or TorchScript), ``outputs`` (camera, times, video, EuRoC / DSO exports),
``score`` (simulated recordings only: against the simulator's truth).
"""
