"""Demonstrations on disk: kinesthetic recordings of the end effector, with camera images.

A demonstration is a folder (the format is specified in ``docs/demonstrations.md``)::

    demo_001/
      recording.csv            t,x,y,z,roll,pitch,yaw,fx,fy,fz,tx,ty,tz (s, m, rad, N, N·m)
      metadata.json            format, version, rate_hz, units, conventions, images, ...
      images/roll_01_begin.png top-camera images at the beginning/end of each roll sequence
      ground_truth/labels.csv  optional: the simulated teacher's phase labels (never read
                               by ``read_demonstration``; ``read_ground_truth`` reads it)

The public API is re-exported here; the modules, by concern:

* ``format``: the vocabulary (channels, units, conventions, file names, metadata keys),
  ``DemonstrationError``, ``DemoImage``, ``PhaseLabel``;
* ``demonstration``: ``Demonstration`` (checked on construction);
* ``checks``: the checks of a series, metadata, camera, images and labels;
* ``tables``: CSV tables read with line-exact errors and written bit-exact (``repr``);
* ``folder``: ``write_demonstration`` (atomic), ``read_demonstration``,
  ``read_ground_truth``, ``list_demonstrations``, PNG images;
* ``units``: column aliases, unit tokens and header parsing of a user's recording;
* ``importing``: ``import_recording`` of a user's CSV or folder, converted to SI;
* ``plots``: ``plot_recording`` (Figure 2.3) and ``plot_dough_evolution`` (Figure 2.1);
  matplotlib, so import it on its own (``from knowexec.knowledge.demos.plots import ...``).

Orientation helpers (``rpy_to_matrix``, ``quaternion_to_rpy``) are ``knowexec.transforms``'
in this format's convention, re-exported. Every problem a user can cause raises
``DemonstrationError`` naming the file, the line (1-based) or key, the column, and the fix.
"""
from __future__ import annotations

from knowexec.transforms import quaternion_to_rpy, rpy_to_matrix

from .demonstration import Demonstration
from .folder import list_demonstrations, read_demonstration, read_ground_truth, write_demonstration
from .format import (
    CAMERA_KEYS, CHANNELS, COLUMNS, DESCRIPTIVE_KEYS, FORMAT_NAME, FORMAT_VERSION, GROUND_TRUTH,
    IMAGE_LABELS, IMAGES_DIR, LABEL_COLUMNS, METADATA, ORIENTATION, PHASES, RATE_TOL, RECORDING,
    STRUCTURAL_KEYS, UNITS, DemoImage, DemonstrationError, PhaseLabel, image_file,
)
from .importing import DEG_SLIP_RAD, MM_SLIP_M, MS_SLIP_S, QUAT_NORM_TOL, import_recording
from .units import QUATERNION

__all__ = [
    "CAMERA_KEYS", "CHANNELS", "COLUMNS", "DEG_SLIP_RAD", "DESCRIPTIVE_KEYS", "FORMAT_NAME",
    "FORMAT_VERSION", "GROUND_TRUTH", "IMAGE_LABELS", "IMAGES_DIR", "LABEL_COLUMNS", "METADATA",
    "MM_SLIP_M", "MS_SLIP_S", "ORIENTATION", "PHASES", "QUATERNION", "QUAT_NORM_TOL", "RATE_TOL",
    "RECORDING", "STRUCTURAL_KEYS", "UNITS",
    "DemoImage", "Demonstration", "DemonstrationError", "PhaseLabel",
    "image_file", "import_recording", "list_demonstrations", "quaternion_to_rpy",
    "read_demonstration", "read_ground_truth", "rpy_to_matrix", "write_demonstration",
]
