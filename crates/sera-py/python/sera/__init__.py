"""sera: reactive whole-body obstacle avoidance between collaborating robot arms.

The scene's kinematics, collision and clearance (batched over numpy arrays, on every core),
the VAE and the roadmap, from the Rust library (``sera._sera``). Errors are
``FileNotFoundError`` for a missing file and ``ValueError`` for bad input, with the
messages of the ``sera`` command line.

>>> import numpy as np, sera
>>> scene = sera.Scene.load("builtin:dual_manipulator_h")
>>> float(scene.clearance(np.zeros((1, 12)))[0]) > 0
True
"""

from ._sera import Controller, Model, Roadmap, Scene, __version__, generate

__all__ = ["Scene", "Model", "Roadmap", "Controller", "generate", "__version__"]
