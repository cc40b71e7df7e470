"""Data-format facts, each defined once: what the files and the sensors are.

The lowest layer above ``src.utils`` (it imports nothing else of the project), so that the
simulator, the readers, the processing, the DataModules, the networks and the evaluation all take
the same facts from here (``docs/formats.md``, ``docs/conventions.md``):

- :mod:`src.formats.sensor`: camera calibration types (Kalibr), the TUM-RS sensor (raw size, row
  delay, readout) and the timing rules (raw row delay, processed row delay, a row's time);
- :mod:`src.formats.processed`: facts of the processed layout the networks depend on (pose scale,
  IMU channels per sensor setting, the image-size multiple);
- :mod:`src.formats.textio`: the text tables of raw recordings (IMU, poses, frame lists);
- :mod:`src.formats.whu`: the configurable layout of WHU-style recordings;
- :mod:`src.formats.description`: the description file ``recording.yaml`` of any other layout,
  :mod:`src.formats.units`: the units a file may state, :mod:`src.formats.video`: video
  container facts checked before decoding.
"""
