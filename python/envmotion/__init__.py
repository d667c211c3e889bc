# envmotion for Python: datasets with numpy, the PyTorch trainer, .emw model files, and (when built) the runtime.
# SPDX-License-Identifier: MIT
"""envmotion from Python.

Pure Python (numpy; torch for training):
  envmotion.data    .emds datasets as numpy memory maps, the C++ trainer's truncated-BPTT windows
  envmotion.emw     .emw model files (write / read, PyTorch state dicts)
  envmotion.ensemble  K models of one shape as one LSTM that outputs their mean: ``python3 -m envmotion.ensemble``
  envmotion.model   the LSTM + Dense network and its loss weights in PyTorch
  envmotion.train   the trainer: ``python3 -m envmotion.train`` or ``torchrun ... -m envmotion.train``

Compiled (pybind11, CMake target envmotion_python, found under build/python):
  envmotion.Model, envmotion.Driver, envmotion.Scene, read_bvh, ... (docs/python.md). Without the
  compiled module these names are absent and ``envmotion.has_runtime`` is False.
"""
__version__ = "0.1.0"

try:
    from ._envmotion import *  # noqa: F401,F403
    from ._envmotion import __doc__ as _runtime_doc  # noqa: F401
    has_runtime = True
except ImportError as _e:  # the pure-Python package alone (PYTHONPATH=python, or pip install ./python)
    has_runtime = False
    runtime_import_error = str(_e)
