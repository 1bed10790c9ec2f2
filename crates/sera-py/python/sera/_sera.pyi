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
    def in_collision(self, q: npt.NDArray[np.float64], arms_only: bool = False) -> npt.NDArray[np.bool_]:
        """Rows (N, dof1 + dof2) → (N,) collision flags, in parallel."""
    def clearance(self, q: npt.NDArray[np.float64], arms_only: bool = False) -> npt.NDArray[np.float64]:
        """Rows (N, dof1 + dof2) → (N,) clearances in metres (0 when colliding), in parallel."""
    def base(self, arm: int) -> npt.NDArray[np.float64]:
        """World pose (4×4) of arm ``arm``'s root link: where another simulator places its URDF."""
    def joint_limits(self, arm: int) -> Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """(lower, upper) joint limits in radians."""
    def joint_names(self, arm: int) -> List[str]: ...
    def end_link(self, arm: int) -> str:
        """The link whose origin targets are for."""
    def boxes(self) -> List[Tuple[str, npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
        """Static boxes: (name, full sizes (3,), world pose 4×4)."""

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
    def sensor_names(self) -> List[Tuple[str, str]]:
        """(sensor name, link) per sensor, in the order of ``ranges``."""
    def sensor_frames(self, q: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
        """(N, 4, 4) world poses of the sensors with arm_2 at ``q``; boresight = frame x axis."""
    def sensor_model(self) -> Dict[str, Any]:
        """kind, period_s, half_angle_rad, min/max_range_m, noise_sigma_m, bundle (K, 3)."""
    def step(
        self,
        t: float,
        q: npt.NDArray[np.float64],
        target: npt.NDArray[np.float64],
        target_index: int = 0,
        ranges: Optional[npt.NDArray[np.float64]] = None,
        read: Optional[npt.NDArray[np.int64]] = None,
    ) -> npt.NDArray[np.float64]:
        """The next setpoint. ``ranges``: the readings of this cycle (m; NaN = no echo, below
        the minimum range = something in the blind zone), one per sensor, or those of the
        sensors ``read`` names."""
    def telemetry(self) -> Dict[str, Any]:
        """sensed_distance_m, safety_m, speed_scale, stopped, evading, replans, stops,
        evasions, compute_s (plans and replans, wall clock), obstacles, roadmap_nodes."""

class Scenario:
    """An episode's definition drawn from its seed exactly as ``sera run`` draws it."""

    def __init__(
        self, scene: Scene, seed: int, mode: str = "a", behaviour: str = "scripted", time_limit: float = 20.0
    ) -> None: ...
    @property
    def seed(self) -> int: ...
    @property
    def q1_start(self) -> npt.NDArray[np.float64]: ...
    @property
    def q2_start(self) -> npt.NDArray[np.float64]: ...
    @property
    def targets(self) -> List[Tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]]:
        """arm_2's targets: (end-effector position (3,), joint goal) in order."""
    @property
    def dt(self) -> float:
        """The simulator step (s)."""
    @property
    def time_limit(self) -> float:
        """Per target (s)."""
    def to_dict(self) -> Dict[str, Any]: ...
    def arm1(self) -> "Arm1":
        """arm_1's behaviour at its start."""

class Arm1:
    """arm_1's behaviour stepped one simulator step at a time (sera's simulator's motion)."""

    def step(
        self,
        q1: npt.NDArray[np.float64],
        step: int,
        target: int,
        q2: Optional[npt.NDArray[np.float64]] = None,
    ) -> npt.NDArray[np.float64]:
        """arm_1's joints after step ``step`` with arm_2 heading to target ``target``."""
    @property
    def goal(self) -> npt.NDArray[np.float64]: ...

class Sensors:
    """sera's simulated sensors on arm_2, read on the true scene."""

    def __init__(
        self, scene: Scene, sensors: Optional[str] = None, sensor: str = "ultrasonic", seed: int = 0
    ) -> None: ...
    def __len__(self) -> int: ...
    def poll(
        self, t: float, q1: npt.NDArray[np.float64], q2: npt.NDArray[np.float64]
    ) -> Tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
        """(indices, ranges) of the sensors due at ``t``: ``Controller.step``'s ``read``, ``ranges``."""
    def model(self) -> Dict[str, Any]: ...

def move_toward(
    q: npt.NDArray[np.float64], goal: npt.NDArray[np.float64], step: float
) -> npt.NDArray[np.float64]:
    """``q`` moved toward ``goal`` by at most ``step`` per joint along the straight line."""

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

def table1(
    model: str,
    graph: str,
    sera_graph: Optional[str] = None,
    mpnet: Optional[str] = None,
    trials: int = 100,
    seed: int = 0,
    behaviours: str = "scripted,random,adversarial",
    methods: Optional[str] = None,
    time_limit: float = 20.0,
    out: Optional[str] = None,
    threads: Optional[int] = None,
) -> Dict[str, Any]:
    """The fields of ``table1.json`` and ``markdown``; ``out``: also write the table's files."""
