from google.protobuf.internal import containers as _containers
from google.protobuf.internal import enum_type_wrapper as _enum_type_wrapper
from google.protobuf import descriptor as _descriptor
from google.protobuf import message as _message
from collections.abc import Iterable as _Iterable, Mapping as _Mapping
from typing import ClassVar as _ClassVar, Optional as _Optional, Union as _Union

DESCRIPTOR: _descriptor.FileDescriptor

class Task(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    TASK_UNSPECIFIED: _ClassVar[Task]
    TASK_EXPLORE: _ClassVar[Task]
    TASK_NAVIGATE: _ClassVar[Task]

class Status(int, metaclass=_enum_type_wrapper.EnumTypeWrapper):
    __slots__ = ()
    STATUS_UNSPECIFIED: _ClassVar[Status]
    MOVING: _ClassVar[Status]
    EXPLORATION_COMPLETE: _ClassVar[Status]
    GOAL_REACHED: _ClassVar[Status]
    NO_REACHABLE_FRONTIER: _ClassVar[Status]
    ROBOT_IN_OBSTACLE: _ClassVar[Status]
    GOAL_UNREACHABLE: _ClassVar[Status]
    STEP_LIMIT: _ClassVar[Status]
TASK_UNSPECIFIED: Task
TASK_EXPLORE: Task
TASK_NAVIGATE: Task
STATUS_UNSPECIFIED: Status
MOVING: Status
EXPLORATION_COMPLETE: Status
GOAL_REACHED: Status
NO_REACHABLE_FRONTIER: Status
ROBOT_IN_OBSTACLE: Status
GOAL_UNREACHABLE: Status
STEP_LIMIT: Status

class Point(_message.Message):
    __slots__ = ("x", "y")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ...) -> None: ...

class Pose(_message.Message):
    __slots__ = ("x", "y", "yaw")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    YAW_FIELD_NUMBER: _ClassVar[int]
    x: float
    y: float
    yaw: float
    def __init__(self, x: _Optional[float] = ..., y: _Optional[float] = ..., yaw: _Optional[float] = ...) -> None: ...

class Cell(_message.Message):
    __slots__ = ("x", "y")
    X_FIELD_NUMBER: _ClassVar[int]
    Y_FIELD_NUMBER: _ClassVar[int]
    x: int
    y: int
    def __init__(self, x: _Optional[int] = ..., y: _Optional[int] = ...) -> None: ...

class Grid(_message.Message):
    __slots__ = ("width", "height", "resolution", "origin", "data", "png", "occupied_threshold", "free_threshold")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RESOLUTION_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    PNG_FIELD_NUMBER: _ClassVar[int]
    OCCUPIED_THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    FREE_THRESHOLD_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    resolution: float
    origin: Point
    data: bytes
    png: bytes
    occupied_threshold: int
    free_threshold: int
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., resolution: _Optional[float] = ..., origin: _Optional[_Union[Point, _Mapping]] = ..., data: _Optional[bytes] = ..., png: _Optional[bytes] = ..., occupied_threshold: _Optional[int] = ..., free_threshold: _Optional[int] = ...) -> None: ...

class Extras(_message.Message):
    __slots__ = ("predictions", "probability", "graph", "png")
    PREDICTIONS_FIELD_NUMBER: _ClassVar[int]
    PROBABILITY_FIELD_NUMBER: _ClassVar[int]
    GRAPH_FIELD_NUMBER: _ClassVar[int]
    PNG_FIELD_NUMBER: _ClassVar[int]
    predictions: bool
    probability: bool
    graph: bool
    png: bool
    def __init__(self, predictions: _Optional[bool] = ..., probability: _Optional[bool] = ..., graph: _Optional[bool] = ..., png: _Optional[bool] = ...) -> None: ...

class PlanRequest(_message.Message):
    __slots__ = ("grid", "pose", "task", "goal", "planner", "n_predictions", "extras", "deadline_ms", "goal_tolerance", "robot_radius")
    GRID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    N_PREDICTIONS_FIELD_NUMBER: _ClassVar[int]
    EXTRAS_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    GOAL_TOLERANCE_FIELD_NUMBER: _ClassVar[int]
    ROBOT_RADIUS_FIELD_NUMBER: _ClassVar[int]
    grid: Grid
    pose: Pose
    task: Task
    goal: Point
    planner: str
    n_predictions: int
    extras: Extras
    deadline_ms: int
    goal_tolerance: float
    robot_radius: float
    def __init__(self, grid: _Optional[_Union[Grid, _Mapping]] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ..., task: _Optional[_Union[Task, str]] = ..., goal: _Optional[_Union[Point, _Mapping]] = ..., planner: _Optional[str] = ..., n_predictions: _Optional[int] = ..., extras: _Optional[_Union[Extras, _Mapping]] = ..., deadline_ms: _Optional[int] = ..., goal_tolerance: _Optional[float] = ..., robot_radius: _Optional[float] = ...) -> None: ...

class GridOut(_message.Message):
    __slots__ = ("width", "height", "resolution", "origin", "data", "png")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RESOLUTION_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    DATA_FIELD_NUMBER: _ClassVar[int]
    PNG_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    resolution: float
    origin: Point
    data: bytes
    png: bytes
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., resolution: _Optional[float] = ..., origin: _Optional[_Union[Point, _Mapping]] = ..., data: _Optional[bytes] = ..., png: _Optional[bytes] = ...) -> None: ...

class ProbabilityMap(_message.Message):
    __slots__ = ("width", "height", "resolution", "origin", "p_free", "png")
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RESOLUTION_FIELD_NUMBER: _ClassVar[int]
    ORIGIN_FIELD_NUMBER: _ClassVar[int]
    P_FREE_FIELD_NUMBER: _ClassVar[int]
    PNG_FIELD_NUMBER: _ClassVar[int]
    width: int
    height: int
    resolution: float
    origin: Point
    p_free: _containers.RepeatedScalarFieldContainer[float]
    png: bytes
    def __init__(self, width: _Optional[int] = ..., height: _Optional[int] = ..., resolution: _Optional[float] = ..., origin: _Optional[_Union[Point, _Mapping]] = ..., p_free: _Optional[_Iterable[float]] = ..., png: _Optional[bytes] = ...) -> None: ...

class GraphNode(_message.Message):
    __slots__ = ("position", "cell", "utility", "visited", "neighbours")
    POSITION_FIELD_NUMBER: _ClassVar[int]
    CELL_FIELD_NUMBER: _ClassVar[int]
    UTILITY_FIELD_NUMBER: _ClassVar[int]
    VISITED_FIELD_NUMBER: _ClassVar[int]
    NEIGHBOURS_FIELD_NUMBER: _ClassVar[int]
    position: Point
    cell: Cell
    utility: int
    visited: bool
    neighbours: _containers.RepeatedScalarFieldContainer[int]
    def __init__(self, position: _Optional[_Union[Point, _Mapping]] = ..., cell: _Optional[_Union[Cell, _Mapping]] = ..., utility: _Optional[int] = ..., visited: _Optional[bool] = ..., neighbours: _Optional[_Iterable[int]] = ...) -> None: ...

class Graph(_message.Message):
    __slots__ = ("nodes", "robot_node")
    NODES_FIELD_NUMBER: _ClassVar[int]
    ROBOT_NODE_FIELD_NUMBER: _ClassVar[int]
    nodes: _containers.RepeatedCompositeFieldContainer[GraphNode]
    robot_node: int
    def __init__(self, nodes: _Optional[_Iterable[_Union[GraphNode, _Mapping]]] = ..., robot_node: _Optional[int] = ...) -> None: ...

class Timings(_message.Message):
    __slots__ = ("queue_ms", "validate_ms", "predict_ms", "graph_ms", "plan_ms", "total_ms")
    QUEUE_MS_FIELD_NUMBER: _ClassVar[int]
    VALIDATE_MS_FIELD_NUMBER: _ClassVar[int]
    PREDICT_MS_FIELD_NUMBER: _ClassVar[int]
    GRAPH_MS_FIELD_NUMBER: _ClassVar[int]
    PLAN_MS_FIELD_NUMBER: _ClassVar[int]
    TOTAL_MS_FIELD_NUMBER: _ClassVar[int]
    queue_ms: float
    validate_ms: float
    predict_ms: float
    graph_ms: float
    plan_ms: float
    total_ms: float
    def __init__(self, queue_ms: _Optional[float] = ..., validate_ms: _Optional[float] = ..., predict_ms: _Optional[float] = ..., graph_ms: _Optional[float] = ..., plan_ms: _Optional[float] = ..., total_ms: _Optional[float] = ...) -> None: ...

class Prediction(_message.Message):
    __slots__ = ("layouts", "z", "probability")
    LAYOUTS_FIELD_NUMBER: _ClassVar[int]
    Z_FIELD_NUMBER: _ClassVar[int]
    PROBABILITY_FIELD_NUMBER: _ClassVar[int]
    layouts: _containers.RepeatedCompositeFieldContainer[GridOut]
    z: _containers.RepeatedScalarFieldContainer[float]
    probability: ProbabilityMap
    def __init__(self, layouts: _Optional[_Iterable[_Union[GridOut, _Mapping]]] = ..., z: _Optional[_Iterable[float]] = ..., probability: _Optional[_Union[ProbabilityMap, _Mapping]] = ...) -> None: ...

class PlanResponse(_message.Message):
    __slots__ = ("status", "waypoint", "waypoint_cell", "path", "prediction", "graph", "timings", "planner", "session")
    STATUS_FIELD_NUMBER: _ClassVar[int]
    WAYPOINT_FIELD_NUMBER: _ClassVar[int]
    WAYPOINT_CELL_FIELD_NUMBER: _ClassVar[int]
    PATH_FIELD_NUMBER: _ClassVar[int]
    PREDICTION_FIELD_NUMBER: _ClassVar[int]
    GRAPH_FIELD_NUMBER: _ClassVar[int]
    TIMINGS_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    SESSION_FIELD_NUMBER: _ClassVar[int]
    status: Status
    waypoint: Point
    waypoint_cell: Cell
    path: _containers.RepeatedCompositeFieldContainer[Point]
    prediction: Prediction
    graph: Graph
    timings: Timings
    planner: str
    session: str
    def __init__(self, status: _Optional[_Union[Status, str]] = ..., waypoint: _Optional[_Union[Point, _Mapping]] = ..., waypoint_cell: _Optional[_Union[Cell, _Mapping]] = ..., path: _Optional[_Iterable[_Union[Point, _Mapping]]] = ..., prediction: _Optional[_Union[Prediction, _Mapping]] = ..., graph: _Optional[_Union[Graph, _Mapping]] = ..., timings: _Optional[_Union[Timings, _Mapping]] = ..., planner: _Optional[str] = ..., session: _Optional[str] = ...) -> None: ...

class PredictRequest(_message.Message):
    __slots__ = ("grid", "pose", "n_predictions", "layouts", "png")
    GRID_FIELD_NUMBER: _ClassVar[int]
    POSE_FIELD_NUMBER: _ClassVar[int]
    N_PREDICTIONS_FIELD_NUMBER: _ClassVar[int]
    LAYOUTS_FIELD_NUMBER: _ClassVar[int]
    PNG_FIELD_NUMBER: _ClassVar[int]
    grid: Grid
    pose: Pose
    n_predictions: int
    layouts: bool
    png: bool
    def __init__(self, grid: _Optional[_Union[Grid, _Mapping]] = ..., pose: _Optional[_Union[Pose, _Mapping]] = ..., n_predictions: _Optional[int] = ..., layouts: _Optional[bool] = ..., png: _Optional[bool] = ...) -> None: ...

class PredictResponse(_message.Message):
    __slots__ = ("prediction", "timings")
    PREDICTION_FIELD_NUMBER: _ClassVar[int]
    TIMINGS_FIELD_NUMBER: _ClassVar[int]
    prediction: Prediction
    timings: Timings
    def __init__(self, prediction: _Optional[_Union[Prediction, _Mapping]] = ..., timings: _Optional[_Union[Timings, _Mapping]] = ...) -> None: ...

class InfoRequest(_message.Message):
    __slots__ = ()
    def __init__(self) -> None: ...

class ModelInfo(_message.Message):
    __slots__ = ("name", "sha256", "bytes", "source", "loaded")
    NAME_FIELD_NUMBER: _ClassVar[int]
    SHA256_FIELD_NUMBER: _ClassVar[int]
    BYTES_FIELD_NUMBER: _ClassVar[int]
    SOURCE_FIELD_NUMBER: _ClassVar[int]
    LOADED_FIELD_NUMBER: _ClassVar[int]
    name: str
    sha256: str
    bytes: int
    source: str
    loaded: bool
    def __init__(self, name: _Optional[str] = ..., sha256: _Optional[str] = ..., bytes: _Optional[int] = ..., source: _Optional[str] = ..., loaded: _Optional[bool] = ...) -> None: ...

class Limits(_message.Message):
    __slots__ = ("max_cells", "max_predictions", "max_body_bytes", "max_sessions", "max_concurrent", "max_queue", "session_idle_s", "deadline_ms")
    MAX_CELLS_FIELD_NUMBER: _ClassVar[int]
    MAX_PREDICTIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_BODY_BYTES_FIELD_NUMBER: _ClassVar[int]
    MAX_SESSIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_CONCURRENT_FIELD_NUMBER: _ClassVar[int]
    MAX_QUEUE_FIELD_NUMBER: _ClassVar[int]
    SESSION_IDLE_S_FIELD_NUMBER: _ClassVar[int]
    DEADLINE_MS_FIELD_NUMBER: _ClassVar[int]
    max_cells: int
    max_predictions: int
    max_body_bytes: int
    max_sessions: int
    max_concurrent: int
    max_queue: int
    session_idle_s: int
    deadline_ms: int
    def __init__(self, max_cells: _Optional[int] = ..., max_predictions: _Optional[int] = ..., max_body_bytes: _Optional[int] = ..., max_sessions: _Optional[int] = ..., max_concurrent: _Optional[int] = ..., max_queue: _Optional[int] = ..., session_idle_s: _Optional[int] = ..., deadline_ms: _Optional[int] = ...) -> None: ...

class ObservationShape(_message.Message):
    __slots__ = ("max_nodes", "feature_dim", "k_slots", "navigate_feature_dim")
    MAX_NODES_FIELD_NUMBER: _ClassVar[int]
    FEATURE_DIM_FIELD_NUMBER: _ClassVar[int]
    K_SLOTS_FIELD_NUMBER: _ClassVar[int]
    NAVIGATE_FEATURE_DIM_FIELD_NUMBER: _ClassVar[int]
    max_nodes: int
    feature_dim: int
    k_slots: int
    navigate_feature_dim: int
    def __init__(self, max_nodes: _Optional[int] = ..., feature_dim: _Optional[int] = ..., k_slots: _Optional[int] = ..., navigate_feature_dim: _Optional[int] = ...) -> None: ...

class InfoResponse(_message.Message):
    __slots__ = ("version", "models", "explore_planners", "navigate_planners", "limits", "observation")
    VERSION_FIELD_NUMBER: _ClassVar[int]
    MODELS_FIELD_NUMBER: _ClassVar[int]
    EXPLORE_PLANNERS_FIELD_NUMBER: _ClassVar[int]
    NAVIGATE_PLANNERS_FIELD_NUMBER: _ClassVar[int]
    LIMITS_FIELD_NUMBER: _ClassVar[int]
    OBSERVATION_FIELD_NUMBER: _ClassVar[int]
    version: str
    models: _containers.RepeatedCompositeFieldContainer[ModelInfo]
    explore_planners: _containers.RepeatedScalarFieldContainer[str]
    navigate_planners: _containers.RepeatedScalarFieldContainer[str]
    limits: Limits
    observation: ObservationShape
    def __init__(self, version: _Optional[str] = ..., models: _Optional[_Iterable[_Union[ModelInfo, _Mapping]]] = ..., explore_planners: _Optional[_Iterable[str]] = ..., navigate_planners: _Optional[_Iterable[str]] = ..., limits: _Optional[_Union[Limits, _Mapping]] = ..., observation: _Optional[_Union[ObservationShape, _Mapping]] = ...) -> None: ...

class ResetRequest(_message.Message):
    __slots__ = ("map_kind", "map", "seed", "task", "start", "goal", "max_steps", "n_predictions", "max_nodes")
    MAP_KIND_FIELD_NUMBER: _ClassVar[int]
    MAP_FIELD_NUMBER: _ClassVar[int]
    SEED_FIELD_NUMBER: _ClassVar[int]
    TASK_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    N_PREDICTIONS_FIELD_NUMBER: _ClassVar[int]
    MAX_NODES_FIELD_NUMBER: _ClassVar[int]
    map_kind: str
    map: Grid
    seed: int
    task: Task
    start: Cell
    goal: Cell
    max_steps: int
    n_predictions: int
    max_nodes: int
    def __init__(self, map_kind: _Optional[str] = ..., map: _Optional[_Union[Grid, _Mapping]] = ..., seed: _Optional[int] = ..., task: _Optional[_Union[Task, str]] = ..., start: _Optional[_Union[Cell, _Mapping]] = ..., goal: _Optional[_Union[Cell, _Mapping]] = ..., max_steps: _Optional[int] = ..., n_predictions: _Optional[int] = ..., max_nodes: _Optional[int] = ...) -> None: ...

class EpisodeState(_message.Message):
    __slots__ = ("session", "status", "done", "steps", "max_steps", "travel_m", "explored_rate", "robot", "reward")
    SESSION_FIELD_NUMBER: _ClassVar[int]
    STATUS_FIELD_NUMBER: _ClassVar[int]
    DONE_FIELD_NUMBER: _ClassVar[int]
    STEPS_FIELD_NUMBER: _ClassVar[int]
    MAX_STEPS_FIELD_NUMBER: _ClassVar[int]
    TRAVEL_M_FIELD_NUMBER: _ClassVar[int]
    EXPLORED_RATE_FIELD_NUMBER: _ClassVar[int]
    ROBOT_FIELD_NUMBER: _ClassVar[int]
    REWARD_FIELD_NUMBER: _ClassVar[int]
    session: str
    status: Status
    done: bool
    steps: int
    max_steps: int
    travel_m: float
    explored_rate: float
    robot: Cell
    reward: float
    def __init__(self, session: _Optional[str] = ..., status: _Optional[_Union[Status, str]] = ..., done: _Optional[bool] = ..., steps: _Optional[int] = ..., max_steps: _Optional[int] = ..., travel_m: _Optional[float] = ..., explored_rate: _Optional[float] = ..., robot: _Optional[_Union[Cell, _Mapping]] = ..., reward: _Optional[float] = ...) -> None: ...

class ResetResponse(_message.Message):
    __slots__ = ("state", "width", "height", "resolution", "start", "goal", "max_nodes")
    STATE_FIELD_NUMBER: _ClassVar[int]
    WIDTH_FIELD_NUMBER: _ClassVar[int]
    HEIGHT_FIELD_NUMBER: _ClassVar[int]
    RESOLUTION_FIELD_NUMBER: _ClassVar[int]
    START_FIELD_NUMBER: _ClassVar[int]
    GOAL_FIELD_NUMBER: _ClassVar[int]
    MAX_NODES_FIELD_NUMBER: _ClassVar[int]
    state: EpisodeState
    width: int
    height: int
    resolution: float
    start: Cell
    goal: Cell
    max_nodes: int
    def __init__(self, state: _Optional[_Union[EpisodeState, _Mapping]] = ..., width: _Optional[int] = ..., height: _Optional[int] = ..., resolution: _Optional[float] = ..., start: _Optional[_Union[Cell, _Mapping]] = ..., goal: _Optional[_Union[Cell, _Mapping]] = ..., max_nodes: _Optional[int] = ...) -> None: ...

class StepRequest(_message.Message):
    __slots__ = ("session", "slot", "waypoint", "planner")
    SESSION_FIELD_NUMBER: _ClassVar[int]
    SLOT_FIELD_NUMBER: _ClassVar[int]
    WAYPOINT_FIELD_NUMBER: _ClassVar[int]
    PLANNER_FIELD_NUMBER: _ClassVar[int]
    session: str
    slot: int
    waypoint: Cell
    planner: str
    def __init__(self, session: _Optional[str] = ..., slot: _Optional[int] = ..., waypoint: _Optional[_Union[Cell, _Mapping]] = ..., planner: _Optional[str] = ...) -> None: ...

class StepResponse(_message.Message):
    __slots__ = ("state",)
    STATE_FIELD_NUMBER: _ClassVar[int]
    state: EpisodeState
    def __init__(self, state: _Optional[_Union[EpisodeState, _Mapping]] = ...) -> None: ...

class ObserveRequest(_message.Message):
    __slots__ = ("session", "critic", "belief", "label", "costs", "trust_region", "rollout", "rollout_slots", "rollout_steps")
    SESSION_FIELD_NUMBER: _ClassVar[int]
    CRITIC_FIELD_NUMBER: _ClassVar[int]
    BELIEF_FIELD_NUMBER: _ClassVar[int]
    LABEL_FIELD_NUMBER: _ClassVar[int]
    COSTS_FIELD_NUMBER: _ClassVar[int]
    TRUST_REGION_FIELD_NUMBER: _ClassVar[int]
    ROLLOUT_FIELD_NUMBER: _ClassVar[int]
    ROLLOUT_SLOTS_FIELD_NUMBER: _ClassVar[int]
    ROLLOUT_STEPS_FIELD_NUMBER: _ClassVar[int]
    session: str
    critic: bool
    belief: bool
    label: str
    costs: bool
    trust_region: bool
    rollout: str
    rollout_slots: _containers.RepeatedScalarFieldContainer[int]
    rollout_steps: int
    def __init__(self, session: _Optional[str] = ..., critic: _Optional[bool] = ..., belief: _Optional[bool] = ..., label: _Optional[str] = ..., costs: _Optional[bool] = ..., trust_region: _Optional[bool] = ..., rollout: _Optional[str] = ..., rollout_slots: _Optional[_Iterable[int]] = ..., rollout_steps: _Optional[int] = ...) -> None: ...

class GraphObservation(_message.Message):
    __slots__ = ("n_nodes", "max_nodes", "feature_dim", "node_inputs", "node_padding_mask", "edge_mask", "current_index", "current_edge", "edge_padding_mask", "cells")
    N_NODES_FIELD_NUMBER: _ClassVar[int]
    MAX_NODES_FIELD_NUMBER: _ClassVar[int]
    FEATURE_DIM_FIELD_NUMBER: _ClassVar[int]
    NODE_INPUTS_FIELD_NUMBER: _ClassVar[int]
    NODE_PADDING_MASK_FIELD_NUMBER: _ClassVar[int]
    EDGE_MASK_FIELD_NUMBER: _ClassVar[int]
    CURRENT_INDEX_FIELD_NUMBER: _ClassVar[int]
    CURRENT_EDGE_FIELD_NUMBER: _ClassVar[int]
    EDGE_PADDING_MASK_FIELD_NUMBER: _ClassVar[int]
    CELLS_FIELD_NUMBER: _ClassVar[int]
    n_nodes: int
    max_nodes: int
    feature_dim: int
    node_inputs: _containers.RepeatedScalarFieldContainer[float]
    node_padding_mask: _containers.RepeatedScalarFieldContainer[int]
    edge_mask: bytes
    current_index: int
    current_edge: _containers.RepeatedScalarFieldContainer[int]
    edge_padding_mask: _containers.RepeatedScalarFieldContainer[int]
    cells: _containers.RepeatedCompositeFieldContainer[Cell]
    def __init__(self, n_nodes: _Optional[int] = ..., max_nodes: _Optional[int] = ..., feature_dim: _Optional[int] = ..., node_inputs: _Optional[_Iterable[float]] = ..., node_padding_mask: _Optional[_Iterable[int]] = ..., edge_mask: _Optional[bytes] = ..., current_index: _Optional[int] = ..., current_edge: _Optional[_Iterable[int]] = ..., edge_padding_mask: _Optional[_Iterable[int]] = ..., cells: _Optional[_Iterable[_Union[Cell, _Mapping]]] = ...) -> None: ...

class ObserveResponse(_message.Message):
    __slots__ = ("state", "policy", "critic", "belief", "label_slot", "slot_costs", "trust_region", "rollout_costs")
    STATE_FIELD_NUMBER: _ClassVar[int]
    POLICY_FIELD_NUMBER: _ClassVar[int]
    CRITIC_FIELD_NUMBER: _ClassVar[int]
    BELIEF_FIELD_NUMBER: _ClassVar[int]
    LABEL_SLOT_FIELD_NUMBER: _ClassVar[int]
    SLOT_COSTS_FIELD_NUMBER: _ClassVar[int]
    TRUST_REGION_FIELD_NUMBER: _ClassVar[int]
    ROLLOUT_COSTS_FIELD_NUMBER: _ClassVar[int]
    state: EpisodeState
    policy: GraphObservation
    critic: GraphObservation
    belief: GridOut
    label_slot: int
    slot_costs: _containers.RepeatedScalarFieldContainer[float]
    trust_region: _containers.RepeatedScalarFieldContainer[bool]
    rollout_costs: _containers.RepeatedScalarFieldContainer[float]
    def __init__(self, state: _Optional[_Union[EpisodeState, _Mapping]] = ..., policy: _Optional[_Union[GraphObservation, _Mapping]] = ..., critic: _Optional[_Union[GraphObservation, _Mapping]] = ..., belief: _Optional[_Union[GridOut, _Mapping]] = ..., label_slot: _Optional[int] = ..., slot_costs: _Optional[_Iterable[float]] = ..., trust_region: _Optional[_Iterable[bool]] = ..., rollout_costs: _Optional[_Iterable[float]] = ...) -> None: ...

class CloseRequest(_message.Message):
    __slots__ = ("session",)
    SESSION_FIELD_NUMBER: _ClassVar[int]
    session: str
    def __init__(self, session: _Optional[str] = ...) -> None: ...

class CloseResponse(_message.Message):
    __slots__ = ("closed",)
    CLOSED_FIELD_NUMBER: _ClassVar[int]
    closed: bool
    def __init__(self, closed: _Optional[bool] = ...) -> None: ...
