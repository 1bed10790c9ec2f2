from typing import Any, Dict, List, Optional, Tuple

import numpy as np
import numpy.typing as npt

__version__: str

class Scene:
    """Two arms on a table: kinematics, collision and clearance."""

    @staticmethod
    def load(spec: str) -> "Scene":
        """``builtin:NAME`` or a scene TOML file."""
    @property
    def name(self) -> str: ...
    @property
    def arms(self) -> List[str]:
        """The arms' names, the other arm first, the adaptive one second."""
    @property
    def dof(self) -> List[int]: ...
    def fk(self, arm: int, q: npt.NDArray[np.float64]) -> Dict[str, npt.NDArray[np.float64]]:
        """World pose (4×4) of every link of arm ``arm`` at ``q``."""
    def check(self, q1: npt.NDArray[np.float64], q2: npt.NDArray[np.float64]) -> Dict[str, Any]:
        """The fields of ``sera check --json``."""
    def in_collision(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.bool_]:
        """Rows (N, dof1 + dof2) → (N,) collision flags, in parallel."""
    def clearance(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """Rows (N, dof1 + dof2) → (N,) clearances in metres (0 when colliding), in parallel."""

class Model:
    """A trained VAE (``sera train``'s directory)."""

    @staticmethod
    def load(dir: str) -> "Model": ...
    @property
    def latent(self) -> int: ...
    @property
    def joint_columns(self) -> List[str]: ...
    def encode(
        self, rows: npt.NDArray[np.float32]
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Rows (N, joints + 1) → posterior means and log-variances (N, latent)."""
    def decode(
        self, z: npt.NDArray[np.float32]
    ) -> Tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]:
        """Latents (N, latent) → joints (N, joints) and P(safe) (N,)."""

class Roadmap:
    """A roadmap of the adaptive arm (``sera build-graph``'s directory)."""

    @staticmethod
    def load(dir: str, scene: Scene) -> "Roadmap": ...
    @property
    def nodes(self) -> int: ...
    @property
    def edges(self) -> int: ...
    def plan(
        self, start: npt.NDArray[np.float64], goal: npt.NDArray[np.float64]
    ) -> Dict[str, Any]:
        """{"waypoints": (K, dof), "cost", "times": (K,), "duration_s"}."""

class Controller:
    """SERA's controller for a loop of your own: joints, target and new ranges in, setpoint out."""

    def __init__(
        self,
        scene: Scene,
        roadmap: Roadmap,
        sensors: Optional[str] = None,
        sensor: str = "ultrasonic",
        settings: Optional[str] = None,
    ) -> None: ...
    @property
    def sensors(self) -> int:
        """How many sensors: the length of ``ranges``."""
    def step(
        self,
        t: float,
        q: npt.NDArray[np.float64],
        target: npt.NDArray[np.float64],
        target_index: int = 0,
        ranges: Optional[npt.NDArray[np.float64]] = None,
    ) -> npt.NDArray[np.float64]:
        """The next setpoint; ``ranges``: one per sensor (m, NaN = no echo) when they read."""
    def telemetry(self) -> Dict[str, Any]: ...

def generate(
    scene: str, samples: int, out: str, seed: int = 0, csv: bool = False, threads: Optional[int] = None
) -> Dict[str, Any]:
    """What ``sera generate`` writes into ``out``; returns its ``meta.json``."""

def run_episodes(
    model: str,
    graph: str,
    mode: str = "a",
    behaviour: str = "scripted",
    seed: int = 0,
    episodes: int = 1,
    method: str = "sera",
    sera_graph: Optional[str] = None,
    certify: bool = False,
    time_limit: float = 20.0,
    threads: Optional[int] = None,
) -> List[Dict[str, Any]]:
    """Episode records, the fields of ``sera run --json``'s ``episodes_detail``."""
