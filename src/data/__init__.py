"""Data: readers of raw recordings (``tumrs``, ``whu``), the processing steps and DataModules."""
