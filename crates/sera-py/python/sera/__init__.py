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

from ._sera import (
    Arm1,
    Controller,
    Model,
    Roadmap,
    Scenario,
    Scene,
    Sensors,
    __version__,
    generate,
    move_toward,
)
from ._sera import run_episodes as _run_episodes
from ._sera import table1 as _table1

__all__ = [
    "Scene",
    "Model",
    "Roadmap",
    "Controller",
    "Scenario",
    "Arm1",
    "Sensors",
    "generate",
    "move_toward",
    "run_episodes",
    "table1",
    "__version__",
]


def run_episodes(model, graph, **kwargs):
    """Closed-loop episodes in sera's simulator (what ``sera run`` runs): a list of episode
    records, or a ``pandas.DataFrame`` of them when ``as_frame=True`` and pandas is installed.

    Keywords: ``mode`` ("a" | "b"), ``behaviour``, ``seed``, ``episodes``, ``method``,
    ``sera_graph``, ``certify``, ``time_limit``, ``threads``.
    """
    as_frame = kwargs.pop("as_frame", False)
    records = _run_episodes(model, graph, **kwargs)
    if as_frame:
        import pandas

        return pandas.DataFrame.from_records(records)
    return records


def table1(model, graph, **kwargs):
    """Table 1 as ``sera bench table1`` runs it: a dict with the fields of ``table1.json``
    (``cells``, ``certified``, ``episodes``, ``configuration``, …) and ``markdown``; with
    ``as_frame=True`` (pandas installed) a ``pandas.DataFrame`` of its cells instead.

    Keywords: ``sera_graph``, ``mpnet``, ``trials``, ``seed``, ``behaviours``
    ("scripted,random,adversarial"), ``methods`` (comma-separated), ``time_limit``, ``out``
    (also write ``table1.json``, ``table1.md`` and the figures there), ``threads``.
    """
    as_frame = kwargs.pop("as_frame", False)
    table = _table1(model, graph, **kwargs)
    if as_frame:
        import pandas

        return pandas.json_normalize(table["cells"])
    return table
