"""Results of the server's operations as dataclasses holding numpy arrays.

The same types come back from every client (gRPC, asyncio gRPC, HTTP). Points are world
coordinates in metres; cells are ``(column x, row y)``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import List, Optional, Tuple

import numpy as np

from .grid import Grid

__all__ = [
    "Timings",
    "PlanGraph",
    "PlanResult",
    "PredictResult",
    "ModelInfo",
    "Limits",
    "Info",
    "EpisodeState",
    "ResetResult",
    "GraphObservation",
    "Observation",
    "STATUSES",
]

#: Every status the server reports (why a response has, or has no, waypoint).
STATUSES = (
    "MOVING",
    "EXPLORATION_COMPLETE",
    "GOAL_REACHED",
    "NO_REACHABLE_FRONTIER",
    "ROBOT_IN_OBSTACLE",
    "GOAL_UNREACHABLE",
    "STEP_LIMIT",
)


@dataclass(frozen=True)
class Timings:
    """Milliseconds per stage of one request."""

    queue_ms: float = 0.0
    validate_ms: float = 0.0
    predict_ms: float = 0.0
    graph_ms: float = 0.0
    plan_ms: float = 0.0
    total_ms: float = 0.0


@dataclass
class PlanGraph:
    """The planning graph of a response (``extras.graph``)."""

    #: ``(N, 2)`` float64 node positions (cell centres, metres).
    positions: np.ndarray
    #: ``(N, 2)`` int32 node cells ``(x, y)``.
    cells: np.ndarray
    #: ``(N,)`` uint32 observable frontier counts.
    utility: np.ndarray
    #: ``(N,)`` bool.
    visited: np.ndarray
    #: Per node, the ``uint32`` indices of its neighbours.
    neighbours: List[np.ndarray]
    #: Index of the robot's node, ``None`` when the robot is on no node.
    robot_node: Optional[int]

    @property
    def n_nodes(self) -> int:
        return int(self.positions.shape[0])

    def edges(self) -> np.ndarray:
        """``(E, 2)`` node index pairs ``i < j`` (each undirected edge once)."""
        pairs = {(min(i, int(j)), max(i, int(j))) for i, ns in enumerate(self.neighbours) for j in ns if int(j) != i}
        return np.array(sorted(pairs), dtype=np.int64).reshape(-1, 2)


@dataclass
class PlanResult:
    """One planning decision."""

    #: MOVING, EXPLORATION_COMPLETE, GOAL_REACHED, NO_REACHABLE_FRONTIER, ROBOT_IN_OBSTACLE,
    #: GOAL_UNREACHABLE (see :data:`STATUSES`).
    status: str
    #: ``(2,)`` float64 next waypoint (cell centre, metres); ``None`` unless MOVING.
    waypoint: Optional[np.ndarray]
    #: The waypoint's cell ``(x, y)``; ``None`` unless MOVING.
    waypoint_cell: Optional[Tuple[int, int]]
    #: ``(N, 2)`` float64 path from the robot to its current target (cell centres).
    path: np.ndarray
    #: The planner that decided.
    planner: str
    timings: Timings
    #: ``(K, H, W)`` int8 predicted layouts (-1 unknown, 0 free, 100 occupied), when asked for.
    layouts: Optional[np.ndarray] = None
    #: ``(H, W)`` float32 P(free) per cell, when asked for.
    p_free: Optional[np.ndarray] = None
    #: ``(K, 3)`` float32 conditioning vectors (room, tunnel, outdoor) of the predictions.
    z: Optional[np.ndarray] = None
    #: The planning graph, when asked for.
    graph: Optional[PlanGraph] = None
    #: The stream's session id (streams only).
    session: str = ""

    @property
    def moving(self) -> bool:
        """Whether there is a waypoint to go to."""
        return self.status == "MOVING"


@dataclass
class PredictResult:
    """Layout prediction: P(free) and, when asked for, each layout."""

    #: ``(H, W)`` float32 P(free) per cell, in the request grid's frame.
    p_free: np.ndarray
    #: ``(K, 3)`` float32 conditioning vectors.
    z: np.ndarray
    timings: Timings
    #: ``(K, H, W)`` int8 layouts, when asked for.
    layouts: Optional[np.ndarray] = None
    resolution: float = 0.0
    origin: Tuple[float, float] = (0.0, 0.0)


@dataclass(frozen=True)
class ModelInfo:
    name: str
    sha256: str
    bytes: int
    #: "embedded" or the file it was loaded from.
    source: str
    loaded: bool


@dataclass(frozen=True)
class Limits:
    max_cells: int
    max_predictions: int
    max_body_bytes: int
    max_sessions: int
    max_concurrent: int
    max_queue: int
    session_idle_s: int
    deadline_ms: int


@dataclass(frozen=True)
class Info:
    """Version, models, planners and limits of a server."""

    version: str
    models: Tuple[ModelInfo, ...]
    explore_planners: Tuple[str, ...]
    navigate_planners: Tuple[str, ...]
    limits: Limits

    def planners(self, task: str = "explore") -> Tuple[str, ...]:
        """The planner names of a task ("explore" or "navigate", any case)."""
        t = (task or "explore").strip().lower()
        if t not in ("explore", "navigate"):
            raise ValueError(f"task must be 'explore' or 'navigate', got {task!r}")
        return self.navigate_planners if t == "navigate" else self.explore_planners


@dataclass(frozen=True)
class EpisodeState:
    """Where a simulated episode stands."""

    session: str
    #: MOVING while the episode runs; else why it ended (STEP_LIMIT when it ran out of steps).
    status: str
    done: bool
    steps: int
    max_steps: int
    travel_m: float
    explored_rate: float
    #: The robot's cell ``(x, y)``.
    robot: Tuple[int, int]
    #: Reward of the last step (0 after reset).
    reward: float

    @property
    def truncated(self) -> bool:
        """The episode ran out of steps (Gymnasium's ``truncated``)."""
        return self.done and self.status == "STEP_LIMIT"

    @property
    def terminated(self) -> bool:
        """The episode ended for any other reason (Gymnasium's ``terminated``)."""
        return self.done and self.status != "STEP_LIMIT"


@dataclass(frozen=True)
class ResetResult:
    """A new simulated episode and its map's size."""

    state: EpisodeState
    width: int
    height: int
    resolution: float
    #: Start cell (x, y).
    start: Tuple[int, int] = (0, 0)
    #: Goal cell (x, y) of a navigation episode.
    goal: Optional[Tuple[int, int]] = None
    #: Node rows of this session's observations.
    max_nodes: int = 650

    @property
    def session(self) -> str:
        return self.state.session


@dataclass
class GraphObservation:
    """The spec §6.3 tensors of one graph observation, reshaped."""

    n_nodes: int
    max_nodes: int
    feature_dim: int
    #: ``(max_nodes, feature_dim)`` float32.
    node_inputs: np.ndarray
    #: ``(max_nodes,)`` int8; 1 = padding.
    node_padding_mask: np.ndarray
    #: ``(max_nodes, max_nodes)`` int8; 1 = no edge.
    edge_mask: np.ndarray
    #: Observation index of the robot's node.
    current_index: int
    #: ``(K,)`` int64 observation indices of the robot's neighbour slots (K = 25).
    current_edge: np.ndarray
    #: ``(K,)`` int8; 1 = invalid slot.
    edge_padding_mask: np.ndarray
    #: ``(n, 2)`` int32 cells ``(x, y)`` per observation index.
    cells: np.ndarray

    def valid_slots(self) -> np.ndarray:
        """Indices of the slots a step may take (``edge_padding_mask == 0``)."""
        return np.flatnonzero(self.edge_padding_mask == 0)


@dataclass
class Observation:
    """What ``Simulator.Observe`` returns."""

    state: EpisodeState
    #: The policy's graph tensors (``None`` only from a server that builds none).
    policy: Optional[GraphObservation]
    critic: Optional[GraphObservation] = None
    belief: Optional[Grid] = None
    #: The slot the ``label`` planner would take now (``None`` when it stops or none was asked).
    label_slot: Optional[int] = None
    #: Navigation, when ``costs`` was asked: per policy slot (25,) float32, the step's length plus
    #: the true shortest distance on to the goal (metres; privileged); -1 for invalid slots.
    slot_costs: Optional[np.ndarray] = None
    #: Navigation with predictions, when ``trust_region`` was asked: per policy slot (25,) bool,
    #: whether ``cogniplan`` may take it (its best route is priced no dearer than ``risk+astar``'s
    #: best, on ``risk+astar``'s edge costs); False for invalid slots. ``None`` when not asked or
    #: when the robot cannot move.
    trust_region: Optional[np.ndarray] = None
    #: Navigation, when ``rollout`` was asked: per policy slot (25,) float32, the travel in metres
    #: of taking the slot and then following the ``rollout`` planner to the end (on a copy of the
    #: episode; a rollout that misses the goal also counts the true distance left); -1 for slots
    #: not rolled out.
    rollout_costs: Optional[np.ndarray] = None

    def require_policy(self) -> GraphObservation:
        """The policy tensors, or ``ValueError`` when the response has none."""
        if self.policy is None:
            raise ValueError("this observation has no policy graph tensors")
        return self.policy

