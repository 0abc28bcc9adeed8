"""Type stubs of the native module ``auv_dgm._auv_dgm`` (re-exported by ``auv_dgm``).

Shapes: ``N`` states; a state is ``(x, y, vx, vy)`` in m and m/s; times in s. Every array
returned is float64. Inputs may be any array-like; C-contiguous float64 arrays are read in
place.
"""

import os
from typing import Any, Literal, Mapping, TypedDict

import numpy as np
import numpy.typing as npt

__version__: str

ArrayLike = npt.ArrayLike
Disturbance = Literal["swirl", "current", "constant", "none"]
Preset = Literal["quick", "best", "paper"]
ConfigLike = str | os.PathLike[str] | Mapping[str, Any]

class Trajectory(TypedDict):
    """A closed-loop trajectory, the columns of ``auv-dgm plan --csv``."""

    policy: str
    time: npt.NDArray[np.float64]  # (K,)
    state: npt.NDArray[np.float64]  # (K, 4)
    control: npt.NDArray[np.float64]  # (K,), NaN at the last node
    distance: npt.NDArray[np.float64]  # (K,)
    cost_so_far: npt.NDArray[np.float64]  # (K,), trapezoid running sum
    surrogate_cost: float  # Simpson's rule, as evaluate scores it
    reach_time: float | None
    collision_time: float | None
    target: tuple[float, float]
    radius: float
    horizon: float
    summary: str

class Model:
    """A trained value network with the problem it was trained on."""

    @property
    def path(self) -> str:
        """The model file."""
    @property
    def problem(self) -> dict[str, Any] | None:
        """The configuration it was trained on (None for the authors' networks)."""
    @property
    def protocol(self) -> dict[str, Any]:
        """The problem it is run on: target, radius, horizon, time_step, thrust, friction,
        vehicle (``"dynamic"`` or ``{"kinematic": {"speed": ...}}``), cost, disturbance,
        obstacles."""
    @property
    def warning(self) -> str | None:
        """The warning of ``load`` (a field other than the one it was trained for)."""
    def control(
        self,
        t: float | ArrayLike,
        states: ArrayLike,
        fast: bool = False,
        target: tuple[float, float] | str | None = None,
    ) -> npt.NDArray[np.float64]:
        """The DGM control ``theta = atan2(-dV/dvy, -dV/dvx)`` (eq. (15)), shape (N,), radians;
        ``t`` a float or shape (N,), ``states`` shape (N, 4) (or (N, 2): positions); ``fast``: the f32 lane engine
        (one time only); ``target``: the target of a network conditioned on it (default: the one
        given to ``load``)."""
    def control_remembering(
        self,
        t: float,
        states: ArrayLike,
        deflected: ArrayLike | None = None,
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """The control of vehicles that carry the obstacle guard's memory from step to step,
        as ``rollout`` steers them: ``(controls, deflected)``, shapes (N,); pass ``deflected``
        (the guard's last deflection of each vehicle, NaN for none) to the next call."""
    def value(self, t: float | ArrayLike, states: ArrayLike) -> npt.NDArray[np.float64]:
        """``V(t, s)``, shape (N,)."""
    def value_and_gradient(
        self, t: float | ArrayLike, states: ArrayLike
    ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
        """``V`` (N,) and ``dV/d(t, x, y, vx, vy)`` (N, 5)."""
    def rollout(
        self, state: ArrayLike, truth: str | os.PathLike[str] | None = None
    ) -> Trajectory:
        """The DGM controller's closed-loop trajectory from ``state``, as ``plan`` gives it;
        with ``truth``, sailed in that field while the controller keeps its forecast."""
    def _time_control(
        self, t: float, states: ArrayLike, repeats: int = 10, fast: bool = False
    ) -> list[float]:
        """Seconds of each of ``repeats`` runs of the same control batch inside Rust."""

def load(
    path: str | os.PathLike[str],
    disturbance: Disturbance | None = None,
    current_file: str | os.PathLike[str] | None = None,
    target: tuple[float, float] | str | None = None,
) -> Model:
    """Loads a model file (ours or the authors'); ``disturbance`` replaces its field;
    ``current_file``: a gridded model's forecast file, moved; ``target``: the target a network
    conditioned on it steers for: ``(x, y)`` (m) or ``--target``'s text (``"X,Y"``,
    ``"lon=..,lat=.."``)."""

def baseline_rollout(
    state: ArrayLike, model: Model | None = None, disturbance: Disturbance | None = None
) -> Trajectory:
    """The baseline's trajectory (eq. (17)) on the model's problem or the paper's."""

def evaluate(
    model: Model,
    states: ArrayLike,
    optimal: bool = False,
    truth: str | os.PathLike[str] | None = None,
) -> dict[str, Any]:
    """Tables 1 and 2 against the baseline (and the optimum), the shape of evaluate's JSON;
    with ``truth`` (``--truth``) sailed in that field while the controller keeps its forecast."""

def read_states(
    path: str | os.PathLike[str], model: Model | None = None
) -> npt.NDArray[np.float64]:
    """Initial states from a CSV file as ``--initial-states`` reads them (x,y or lon,lat through
    the model's forecast map), checked for the model's problem; shape (N, 4)."""

def optimal(
    states: ArrayLike,
    disturbance: Disturbance | None = None,
    model: Model | None = None,
    progress: bool = False,
) -> dict[str, Any]:
    """The true optimum of both problems per state, the shape of optimal's JSON."""

def train(
    config: ConfigLike | None,
    out: str | os.PathLike[str],
    steps: int | None = None,
    seed: int | None = None,
    progress: bool = True,
    *,
    preset: Preset = "quick",
    disturbance: Disturbance = "swirl",
    force: bool = False,
    init: str | os.PathLike[str] | None = None,
    target: tuple[float, float] | str | None = None,
) -> Model:
    """Trains into the run directory ``out`` (``init``: warm start from that model's weights on
    the fine-tuning schedule); Ctrl-C keeps a checkpoint (KeyboardInterrupt); ``target``: the
    target the returned model steers for, for a mission conditioned on it."""

def resume(
    out: str | os.PathLike[str],
    steps: int | None = None,
    progress: bool = True,
    target: tuple[float, float] | str | None = None,
) -> Model:
    """Continues the run in ``out`` from its checkpoint."""

def sample_states(
    count: int,
    seed: int = 0,
    config: ConfigLike | None = None,
    distance: tuple[float, float] | None = None,
    target: tuple[float, float] | str | None = None,
) -> npt.NDArray[np.float64]:
    """Initial states as ``auv-dgm sample-states`` draws them (``distance``: ``--distance``;
    ``target``: ``--target``), shape (count, 4)."""

def set_threads(threads: int) -> None:
    """The engine's worker threads (the first call of a process takes effect)."""
