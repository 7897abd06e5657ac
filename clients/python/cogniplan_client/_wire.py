"""Conversions between the client's Python/numpy types and the two wire forms: protobuf messages
(gRPC) and JSON objects (HTTP). Field names are the same in both (see the proto file)."""

from __future__ import annotations

import base64
import math
import operator
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from ._proto import planner_pb2 as pb
from ._images import ImageError, encode_png, read_image
from .errors import InvalidArgument
from .grid import FREE, OCCUPIED, UNKNOWN, Grid, GridLike, RawGrid, integral_cells
from .types import (
    EpisodeState,
    GraphObservation,
    Info,
    Limits,
    ModelInfo,
    Observation,
    PlanGraph,
    PlanResult,
    PredictResult,
    ResetResult,
    Timings,
)

#: A pose: ``(x, y)`` or ``(x, y, yaw)`` in metres / radians, or an object with ``x``, ``y``
#: (and optionally ``yaw``) attributes.
PoseLike = Union[Sequence[float], np.ndarray, Any]
#: A world point ``(x, y)`` in metres.
PointLike = Union[Sequence[float], np.ndarray, Any]
#: A cell ``(column x, row y)``.
CellLike = Union[Sequence[int], np.ndarray, Any]

NO_NODE = 2**32 - 1
TASKS = {"explore": pb.TASK_EXPLORE, "navigate": pb.TASK_NAVIGATE}

#: The ranges of the wire's integer types (the proto file's uint32, uint64 and int32 fields).
U32 = (0, 2**32 - 1)
U64 = (0, 2**64 - 1)
I32 = (-(2**31), 2**31 - 1)


def whole(field: str, v: Any, bounds: Tuple[int, int] = U32) -> int:
    """An integer argument checked before it is sent: a whole number (anything with
    ``__index__``, such as a numpy integer or a 0-d integer array or tensor, or a float without a
    fraction; not a bool) inside its wire type's range. Otherwise :class:`InvalidArgument` naming
    ``field``, the same from every client (protobuf would raise a bare ``ValueError``, JSON would
    reach the server and fail there with another message, and a fraction would be cut off)."""
    if isinstance(v, (bool, np.bool_)) or getattr(v, "dtype", None) == np.bool_:
        raise InvalidArgument(f"must be an integer, got {v!r}", field=field)
    try:
        i = operator.index(v)
    except TypeError:
        try:
            f = float(v)
        except (TypeError, ValueError):
            raise InvalidArgument(f"must be an integer, got {v!r}", field=field) from None
        if not (math.isfinite(f) and f.is_integer()):
            raise InvalidArgument(f"must be a whole number, got {v!r}", field=field) from None
        i = int(f)
    lo, hi = bounds
    if not lo <= i <= hi:
        raise InvalidArgument(f"{i} is outside {lo}..={hi}", field=field)
    return i


def check_stream_options(
    task: str, goal: Any, n_predictions: Any, deadline_ms: Any, goal_tolerance: Any = 0.0, robot_radius: Any = 0.0
) -> None:
    """A stream's options, checked when the stream is made rather than at its first step."""
    if task_name(task) == "explore" and goal is not None:
        raise InvalidArgument("exploration takes no goal: stream with task navigate to drive to it", field="goal")
    whole("n_predictions", n_predictions)
    whole("deadline_ms", deadline_ms)
    if tolerance(goal_tolerance) > 0 and task_name(task) == "explore":
        raise InvalidArgument("exploration has no goal: leave goal_tolerance at 0", field="goal_tolerance")
    metres("robot_radius", robot_radius)


def tolerance(v: Any) -> float:
    """A goal tolerance in metres: finite and >= 0 (``InvalidArgument`` on ``goal_tolerance``).
    The server refuses one > 0 for exploration."""
    return metres("goal_tolerance", v)


def metres(field: str, v: Any) -> float:
    """A length in metres: finite and >= 0 (``InvalidArgument`` on ``field``)."""
    if isinstance(v, (bool, np.bool_, str, bytes)):
        raise InvalidArgument(f"must be a number of metres, got {v!r}", field=field)
    try:
        t = float(v)
    except (TypeError, ValueError):
        raise InvalidArgument(f"must be a number of metres, got {v!r}", field=field) from None
    if not (math.isfinite(t) and t >= 0):
        raise InvalidArgument(f"must be a finite number of metres >= 0, got {v!r}", field=field)
    return t


def task_name(task: str) -> str:
    t = (task or "explore").strip().lower()
    if t not in TASKS:
        raise ValueError(f"task must be 'explore' or 'navigate', got {task!r}")
    return t


def _numbers(p: Any, what: str) -> List[float]:
    """The numbers of a pose or point: its ``x``, ``y`` (and ``yaw``) attributes or keys (a ROS
    message, the JSON form), or a sequence; ``ValueError`` saying the form otherwise."""
    if isinstance(p, Mapping) and "x" in p and "y" in p:
        keys = ("x", "y", "yaw") if "yaw" in p else ("x", "y")
        p = [p[k] for k in keys]
    elif hasattr(p, "x") and hasattr(p, "y"):
        p = [p.x, p.y] + ([p.yaw] if hasattr(p, "yaw") else [])
    try:
        return [float(x) for x in np.asarray(p, dtype=np.float64).reshape(-1)]
    except (TypeError, ValueError):
        raise ValueError(f"{what}, got {p!r}") from None


def pose3(p: PoseLike) -> Tuple[float, float, float]:
    v = _numbers(p, "a pose is (x, y) or (x, y, yaw)")
    if len(v) == 2:
        return (v[0], v[1], 0.0)
    if len(v) == 3:
        return (v[0], v[1], v[2])
    raise ValueError(f"a pose is (x, y) or (x, y, yaw), got {p!r}")


def point2(p: PointLike) -> Tuple[float, float]:
    v = _numbers(p, "a point is (x, y)")
    if len(v) != 2:
        raise ValueError(f"a point is (x, y), got {p!r}")
    return (v[0], v[1])


def cell2(c: CellLike, field: str = "cell") -> Tuple[int, int]:
    if hasattr(c, "x") and hasattr(c, "y"):
        return (whole(field, c.x, I32), whole(field, c.y, I32))
    v = list(np.asarray(c).reshape(-1))
    if len(v) != 2:
        raise ValueError(f"a cell is (x, y), got {c!r}")
    return (whole(field, v[0], I32), whole(field, v[1], I32))


def _raw_cells(data: Any) -> np.ndarray:
    """A :class:`RawGrid`'s cells as int64 values, unchecked but for being whole numbers (bytes
    are int8 cells as they are)."""
    if isinstance(data, (bytes, bytearray, memoryview)):
        return np.frombuffer(bytes(data), dtype=np.int8).astype(np.int64)
    try:
        return integral_cells(np.asarray(data).reshape(-1), "cells").astype(np.int64)
    except ValueError as e:
        raise InvalidArgument(str(e), field="grid.data") from None


def _raw_int8(data: Any) -> bytes:
    if isinstance(data, (bytes, bytearray, memoryview)):
        return bytes(data)
    a = _raw_cells(data)
    # gRPC carries cells as bytes: a value outside -128..127 would arrive as another value
    # (256 as 0, free). Values that fit go as they are, for the server to judge.
    out = (a < -128) | (a > 127)
    if out.any():
        i = int(np.argmax(out))
        raise InvalidArgument(
            f"value {int(a[i])} is not -1 (unknown) or 0..=100 (gRPC carries cells as bytes)", field=f"grid.data[{i}]"
        )
    return a.astype(np.int8).tobytes()


def _raw_values(data: Any) -> List[int]:
    return [int(v) for v in _raw_cells(data)]


# ---------------------------------------------------------------------------- protobuf requests


def grid_pb(g: GridLike) -> pb.Grid:
    if isinstance(g, Grid):
        cells = g.cells()
        return pb.Grid(
            width=cells.shape[1],
            height=cells.shape[0],
            resolution=g.resolution,
            origin=pb.Point(x=g.origin[0], y=g.origin[1]),
            data=cells.tobytes(),
            occupied_threshold=whole("grid.occupied_threshold", g.occupied_threshold, I32),
            free_threshold=whole("grid.free_threshold", g.free_threshold, I32),
        )
    if isinstance(g, RawGrid):
        m = pb.Grid(
            width=whole("grid.width", g.width),
            height=whole("grid.height", g.height),
            resolution=float(g.resolution),
            origin=pb.Point(x=float(g.origin[0]), y=float(g.origin[1])),
            occupied_threshold=whole("grid.occupied_threshold", g.occupied_threshold, I32),
            free_threshold=whole("grid.free_threshold", g.free_threshold, I32),
        )
        if g.data is not None:
            m.data = _raw_int8(g.data)
        if g.png is not None:
            m.png = bytes(g.png)
        return m
    raise TypeError(f"expected a Grid or RawGrid, got {type(g).__name__}")


def plan_request_pb(
    grid: GridLike,
    pose: PoseLike,
    *,
    task: str = "explore",
    goal: Optional[PointLike] = None,
    planner: str = "",
    n_predictions: int = 0,
    predictions: bool = False,
    probability: bool = False,
    graph: bool = False,
    deadline_ms: int = 0,
    goal_tolerance: float = 0.0,
    robot_radius: float = 0.0,
    png: bool = False,
) -> pb.PlanRequest:
    x, y, yaw = pose3(pose)
    r = pb.PlanRequest(
        grid=grid_pb(grid),
        pose=pb.Pose(x=x, y=y, yaw=yaw),
        task=TASKS[task_name(task)],
        planner=planner or "",
        n_predictions=whole("n_predictions", n_predictions),
        extras=pb.Extras(predictions=bool(predictions), probability=bool(probability), graph=bool(graph), png=bool(png)),
        deadline_ms=whole("deadline_ms", deadline_ms),
        goal_tolerance=tolerance(goal_tolerance),
        robot_radius=metres("robot_radius", robot_radius),
    )
    if goal is not None:
        gx, gy = point2(goal)
        r.goal.CopyFrom(pb.Point(x=gx, y=gy))
    return r


def predict_request_pb(
    grid: GridLike, pose: PoseLike, *, n_predictions: int = 0, layouts: bool = False, png: bool = False
) -> pb.PredictRequest:
    x, y, yaw = pose3(pose)
    return pb.PredictRequest(
        grid=grid_pb(grid),
        pose=pb.Pose(x=x, y=y, yaw=yaw),
        n_predictions=whole("n_predictions", n_predictions),
        layouts=bool(layouts),
        png=bool(png),
    )


def reset_request_pb(
    *,
    map_kind: str = "",
    map: Optional[GridLike] = None,
    seed: int = 0,
    task: str = "explore",
    start: Optional[CellLike] = None,
    goal: Optional[CellLike] = None,
    max_steps: int = 0,
    n_predictions: int = 0,
    max_nodes: int = 0,
) -> pb.ResetRequest:
    r = pb.ResetRequest(
        map_kind=map_kind or "",
        seed=whole("seed", seed, U64),
        task=TASKS[task_name(task)],
        max_steps=whole("max_steps", max_steps),
        n_predictions=whole("n_predictions", n_predictions),
        max_nodes=whole("max_nodes", max_nodes),
    )
    if map is not None:
        r.map.CopyFrom(grid_pb(map))
    if start is not None:
        sx, sy = cell2(start, "start")
        r.start.CopyFrom(pb.Cell(x=sx, y=sy))
    if goal is not None:
        gx, gy = cell2(goal, "goal")
        r.goal.CopyFrom(pb.Cell(x=gx, y=gy))
    return r


def observe_fields(
    session: str,
    critic: bool,
    belief: bool,
    label: str,
    costs: bool,
    trust_region: bool,
    rollout: str,
    rollout_slots: Optional[Sequence[int]],
    rollout_steps: int,
) -> Dict[str, Any]:
    """The fields of an Observe request: the gRPC message's keywords and the JSON body alike."""
    return {
        "session": session,
        "critic": bool(critic),
        "belief": bool(belief),
        "label": label,
        "costs": bool(costs),
        "trust_region": bool(trust_region),
        "rollout": rollout,
        "rollout_slots": [whole("rollout_slots", s) for s in (() if rollout_slots is None else rollout_slots)],
        "rollout_steps": whole("rollout_steps", rollout_steps),
    }


def step_request_pb(
    session: str, *, slot: Optional[int] = None, waypoint: Optional[CellLike] = None, planner: Optional[str] = None
) -> pb.StepRequest:
    r = pb.StepRequest(session=session)
    if slot is not None:
        r.slot = whole("slot", slot)
    if waypoint is not None:
        wx, wy = cell2(waypoint, "waypoint")
        r.waypoint.CopyFrom(pb.Cell(x=wx, y=wy))
    if planner is not None:
        r.planner = planner
    return r


def _check_one_action(slot: Any, waypoint: Any, planner: Any) -> None:
    # A protobuf oneof keeps only the last field set, so several actions cannot even be sent
    # over gRPC; refuse them on both transports alike.
    n = sum(v is not None for v in (slot, waypoint, planner))
    if n > 1:
        raise ValueError("give exactly one of slot, waypoint, planner")


# -------------------------------------------------------------------------------- JSON requests


def grid_json(g: GridLike) -> Dict[str, Any]:
    if isinstance(g, Grid):
        # The cells as the server's belief PNG (classified here with the grid's thresholds, which
        # are sent too and checked there): a 4000x4000 grid is about 100 kB instead of 64 MB of
        # JSON numbers, 2.9 s a plan here before. RawGrid sends `data` as numbers.
        img = g.to_image()
        d: Dict[str, Any] = {
            "width": img.shape[1],
            "height": img.shape[0],
            "resolution": g.resolution,
            "origin": {"x": g.origin[0], "y": g.origin[1]},
            "png_base64": base64.b64encode(encode_png(img, level=1)).decode("ascii"),
        }
    elif isinstance(g, RawGrid):
        d = {
            "width": whole("grid.width", g.width),
            "height": whole("grid.height", g.height),
            "resolution": float(g.resolution),
            "origin": {"x": float(g.origin[0]), "y": float(g.origin[1])},
        }
        if g.data is not None:
            d["data"] = _raw_values(g.data)
        if g.png is not None:
            d["png_base64"] = base64.b64encode(bytes(g.png)).decode("ascii")
    else:
        raise TypeError(f"expected a Grid or RawGrid, got {type(g).__name__}")
    occupied = whole("grid.occupied_threshold", g.occupied_threshold, I32)
    free = whole("grid.free_threshold", g.free_threshold, I32)
    if occupied:
        d["occupied_threshold"] = occupied
    if free:
        d["free_threshold"] = free
    return d


def _finite(field: str, v: Sequence[float]) -> None:
    # JSON has no NaN/inf, so these cannot reach the server over HTTP; answer as it would.
    if not all(np.isfinite(v)):
        raise InvalidArgument(f"must be finite, got {tuple(v)} (JSON cannot carry NaN or infinity)", field=field)


def _finite_pose(x: float, y: float, yaw: float) -> None:
    # The fields the server names for the same mistake over gRPC.
    _finite("pose", (x, y))
    _finite("pose.yaw", (yaw,))


def plan_request_json(
    grid: GridLike,
    pose: PoseLike,
    *,
    task: str = "explore",
    goal: Optional[PointLike] = None,
    planner: str = "",
    n_predictions: int = 0,
    predictions: bool = False,
    probability: bool = False,
    graph: bool = False,
    deadline_ms: int = 0,
    goal_tolerance: float = 0.0,
    robot_radius: float = 0.0,
    png: bool = False,
) -> Dict[str, Any]:
    x, y, yaw = pose3(pose)
    _finite_pose(x, y, yaw)
    d: Dict[str, Any] = {
        "grid": grid_json(grid),
        "pose": {"x": x, "y": y, "yaw": yaw},
        "task": task_name(task),
        "planner": planner or "",
        "n_predictions": whole("n_predictions", n_predictions),
        "extras": {"predictions": bool(predictions), "probability": bool(probability), "graph": bool(graph), "png": bool(png)},
        "deadline_ms": whole("deadline_ms", deadline_ms),
        "goal_tolerance": tolerance(goal_tolerance),
        "robot_radius": metres("robot_radius", robot_radius),
    }
    if goal is not None:
        gx, gy = point2(goal)
        _finite("goal", (gx, gy))
        d["goal"] = {"x": gx, "y": gy}
    return d


def predict_request_json(
    grid: GridLike, pose: PoseLike, *, n_predictions: int = 0, layouts: bool = False, png: bool = False
) -> Dict[str, Any]:
    x, y, yaw = pose3(pose)
    _finite_pose(x, y, yaw)
    return {
        "grid": grid_json(grid),
        "pose": {"x": x, "y": y, "yaw": yaw},
        "n_predictions": whole("n_predictions", n_predictions),
        "layouts": bool(layouts),
        "png": bool(png),
    }


def reset_request_json(
    *,
    map_kind: str = "",
    map: Optional[GridLike] = None,
    seed: int = 0,
    task: str = "explore",
    start: Optional[CellLike] = None,
    goal: Optional[CellLike] = None,
    max_steps: int = 0,
    n_predictions: int = 0,
    max_nodes: int = 0,
) -> Dict[str, Any]:
    d: Dict[str, Any] = {
        "map_kind": map_kind or "",
        "seed": whole("seed", seed, U64),
        "task": task_name(task),
        "max_steps": whole("max_steps", max_steps),
        "n_predictions": whole("n_predictions", n_predictions),
        "max_nodes": whole("max_nodes", max_nodes),
    }
    if map is not None:
        d["map"] = grid_json(map)
    if start is not None:
        sx, sy = cell2(start, "start")
        d["start"] = {"x": sx, "y": sy}
    if goal is not None:
        gx, gy = cell2(goal, "goal")
        d["goal"] = {"x": gx, "y": gy}
    return d


def step_request_json(
    session: str, *, slot: Optional[int] = None, waypoint: Optional[CellLike] = None, planner: Optional[str] = None
) -> Dict[str, Any]:
    d: Dict[str, Any] = {"session": session}
    if slot is not None:
        d["slot"] = whole("slot", slot)
    if waypoint is not None:
        wx, wy = cell2(waypoint, "waypoint")
        d["waypoint"] = {"x": wx, "y": wy}
    if planner is not None:
        d["planner"] = planner
    return d


# ------------------------------------------------------------------------- protobuf responses


def _status(v: int) -> str:
    try:
        return str(pb.Status.Name(v))
    except ValueError:
        return f"STATUS_{v}"


def timings_pb(t: pb.Timings) -> Timings:
    return Timings(t.queue_ms, t.validate_ms, t.predict_ms, t.graph_ms, t.plan_ms, t.total_ms)


def _grey_png(png: bytes, width: int, height: int, label: str) -> np.ndarray:
    """The grey pixels of a PNG the server sent for a ``width`` x ``height`` grid; ``ImageError``
    (a ``ValueError``) when it is broken or of another size."""
    grey = read_image(png)[:, :, 0]
    if grey.shape != (height, width):
        raise ImageError(f"{label} is {grey.shape[1]}x{grey.shape[0]}, the grid {width}x{height}")
    return grey


def _layout_png(png: bytes, width: int, height: int) -> np.ndarray:
    """A layout sent as a PNG (``png=True``: 255 free, 127 unknown, < 100 occupied) as int8 cells."""
    grey = _grey_png(png, width, height, "layout PNG")
    return np.where(grey > 160, FREE, np.where(grey < 100, OCCUPIED, UNKNOWN)).astype(np.int8)


def _p_free_png(png: bytes, width: int, height: int) -> np.ndarray:
    """P(free) sent as a PNG (``png=True``: round(255 p)) as float32 (to within 1/510)."""
    p: np.ndarray = _grey_png(png, width, height, "P(free) PNG").astype(np.float32) / np.float32(255.0)
    return p


def grid_out_pb(g: pb.GridOut) -> Grid:
    if g.png:
        return Grid(_layout_png(g.png, g.width, g.height), g.resolution, (g.origin.x, g.origin.y))
    data = np.frombuffer(g.data, dtype=np.int8).reshape(g.height, g.width)
    return Grid(data.copy(), g.resolution, (g.origin.x, g.origin.y))


def _prediction_pb(p: pb.Prediction) -> Tuple[Optional[np.ndarray], Optional[np.ndarray], Optional[np.ndarray]]:
    layouts = np.stack([grid_out_pb(g).data for g in p.layouts]) if len(p.layouts) else None
    z = np.array(p.z, dtype=np.float32).reshape(-1, 3) if len(p.z) else None
    p_free = None
    if p.HasField("probability"):
        m = p.probability
        if m.png:
            p_free = _p_free_png(m.png, m.width, m.height)
        else:
            p_free = np.array(m.p_free, dtype=np.float32).reshape(m.height, m.width)
    return layouts, z, p_free


def plan_result_pb(r: pb.PlanResponse) -> PlanResult:
    layouts = z = p_free = None
    if r.HasField("prediction"):
        layouts, z, p_free = _prediction_pb(r.prediction)
    graph = None
    if r.HasField("graph"):
        nodes = r.graph.nodes
        graph = PlanGraph(
            positions=np.array([(n.position.x, n.position.y) for n in nodes], dtype=np.float64).reshape(-1, 2),
            cells=np.array([(n.cell.x, n.cell.y) for n in nodes], dtype=np.int32).reshape(-1, 2),
            utility=np.array([n.utility for n in nodes], dtype=np.uint32),
            visited=np.array([n.visited for n in nodes], dtype=bool),
            neighbours=[np.array(n.neighbours, dtype=np.uint32) for n in nodes],
            robot_node=None if r.graph.robot_node == NO_NODE else int(r.graph.robot_node),
        )
    return PlanResult(
        status=_status(r.status),
        waypoint=np.array([r.waypoint.x, r.waypoint.y]) if r.HasField("waypoint") else None,
        waypoint_cell=(r.waypoint_cell.x, r.waypoint_cell.y) if r.HasField("waypoint_cell") else None,
        path=np.array([(p.x, p.y) for p in r.path], dtype=np.float64).reshape(-1, 2),
        planner=r.planner,
        timings=timings_pb(r.timings),
        layouts=layouts,
        p_free=p_free,
        z=z,
        graph=graph,
        session=r.session,
    )


def predict_result_pb(r: pb.PredictResponse) -> PredictResult:
    layouts, z, p_free = _prediction_pb(r.prediction)
    m = r.prediction.probability
    return PredictResult(
        p_free=p_free if p_free is not None else np.zeros((0, 0), np.float32),
        z=z if z is not None else np.zeros((0, 3), np.float32),
        timings=timings_pb(r.timings),
        layouts=layouts,
        resolution=m.resolution,
        origin=(m.origin.x, m.origin.y),
    )


def info_pb(r: pb.InfoResponse) -> Info:
    lim = r.limits
    return Info(
        version=r.version,
        models=tuple(ModelInfo(m.name, m.sha256, m.bytes, m.source, m.loaded) for m in r.models),
        explore_planners=tuple(r.explore_planners),
        navigate_planners=tuple(r.navigate_planners),
        limits=Limits(
            lim.max_cells,
            lim.max_predictions,
            lim.max_body_bytes,
            lim.max_sessions,
            lim.max_concurrent,
            lim.max_queue,
            lim.session_idle_s,
            lim.deadline_ms,
        ),
    )


def state_pb(s: pb.EpisodeState) -> EpisodeState:
    return EpisodeState(
        session=s.session,
        status=_status(s.status),
        done=s.done,
        steps=s.steps,
        max_steps=s.max_steps,
        travel_m=s.travel_m,
        explored_rate=s.explored_rate,
        robot=(s.robot.x, s.robot.y),
        reward=s.reward,
    )


def reset_result_pb(r: pb.ResetResponse) -> ResetResult:
    return ResetResult(
        state_pb(r.state), r.width, r.height, r.resolution,
        start=(r.start.x, r.start.y),
        goal=(r.goal.x, r.goal.y) if r.HasField("goal") else None,
        max_nodes=r.max_nodes,
    )


def graph_obs_pb(o: pb.GraphObservation) -> GraphObservation:
    n, f = o.max_nodes, o.feature_dim
    return GraphObservation(
        n_nodes=o.n_nodes,
        max_nodes=n,
        feature_dim=f,
        node_inputs=np.array(o.node_inputs, dtype=np.float32).reshape(n, f),
        node_padding_mask=np.array(o.node_padding_mask, dtype=np.int8),
        edge_mask=np.frombuffer(o.edge_mask, dtype=np.uint8).astype(np.int8).reshape(n, n),
        current_index=int(o.current_index),
        current_edge=np.array(o.current_edge, dtype=np.int64),
        edge_padding_mask=np.array(o.edge_padding_mask, dtype=np.int8),
        cells=np.array([(c.x, c.y) for c in o.cells], dtype=np.int32).reshape(-1, 2),
    )


def observation_pb(r: pb.ObserveResponse) -> Observation:
    return Observation(
        state=state_pb(r.state),
        policy=graph_obs_pb(r.policy) if r.HasField("policy") else None,
        critic=graph_obs_pb(r.critic) if r.HasField("critic") else None,
        belief=grid_out_pb(r.belief) if r.HasField("belief") else None,
        label_slot=int(r.label_slot) if r.HasField("label_slot") else None,
        slot_costs=np.array(r.slot_costs, dtype=np.float32) if len(r.slot_costs) else None,
        trust_region=np.array(r.trust_region, dtype=bool) if len(r.trust_region) else None,
        rollout_costs=np.array(r.rollout_costs, dtype=np.float32) if len(r.rollout_costs) else None,
    )


# ----------------------------------------------------------------------------- JSON responses


def timings_json(t: Dict[str, Any]) -> Timings:
    return Timings(
        float(t.get("queue_ms", 0.0)),
        float(t.get("validate_ms", 0.0)),
        float(t.get("predict_ms", 0.0)),
        float(t.get("graph_ms", 0.0)),
        float(t.get("plan_ms", 0.0)),
        float(t.get("total_ms", 0.0)),
    )


def _origin_json(o: Optional[Dict[str, Any]]) -> Tuple[float, float]:
    o = o or {}
    return (float(o.get("x", 0.0)), float(o.get("y", 0.0)))


def grid_out_json(g: Dict[str, Any]) -> Grid:
    if g.get("png_base64"):
        cells = _layout_png(base64.b64decode(g["png_base64"]), int(g["width"]), int(g["height"]))
        return Grid(cells, float(g["resolution"]), _origin_json(g.get("origin")))
    data = np.array(g["data"], dtype=np.int8).reshape(int(g["height"]), int(g["width"]))
    return Grid(data, float(g["resolution"]), _origin_json(g.get("origin")))


def _prediction_json(p: Optional[Dict[str, Any]]) -> Tuple[Optional[np.ndarray], Optional[np.ndarray], Optional[np.ndarray]]:
    if not p:
        return None, None, None
    lay = p.get("layouts") or []
    layouts = np.stack([grid_out_json(g).data for g in lay]) if lay else None
    zs = p.get("z") or []
    z = np.array(zs, dtype=np.float32).reshape(-1, 3) if zs else None
    p_free = None
    m = p.get("probability")
    if m and m.get("png_base64"):
        p_free = _p_free_png(base64.b64decode(m["png_base64"]), int(m["width"]), int(m["height"]))
    elif m:
        p_free = np.array(m["p_free"], dtype=np.float32).reshape(int(m["height"]), int(m["width"]))
    return layouts, z, p_free


def plan_result_json(r: Dict[str, Any]) -> PlanResult:
    layouts, z, p_free = _prediction_json(r.get("prediction"))
    graph = None
    g = r.get("graph")
    if g:
        nodes = g["nodes"]
        rn = int(g["robot_node"])
        graph = PlanGraph(
            positions=np.array([(n["position"]["x"], n["position"]["y"]) for n in nodes], dtype=np.float64).reshape(-1, 2),
            cells=np.array([(n["cell"]["x"], n["cell"]["y"]) for n in nodes], dtype=np.int32).reshape(-1, 2),
            utility=np.array([n["utility"] for n in nodes], dtype=np.uint32),
            visited=np.array([n["visited"] for n in nodes], dtype=bool),
            neighbours=[np.array(n["neighbours"], dtype=np.uint32) for n in nodes],
            robot_node=None if rn == NO_NODE else rn,
        )
    wp = r.get("waypoint")
    wc = r.get("waypoint_cell")
    return PlanResult(
        status=str(r["status"]),
        waypoint=np.array([wp["x"], wp["y"]], dtype=np.float64) if wp else None,
        waypoint_cell=(int(wc["x"]), int(wc["y"])) if wc else None,
        path=np.array([(p["x"], p["y"]) for p in r.get("path", [])], dtype=np.float64).reshape(-1, 2),
        planner=str(r.get("planner", "")),
        timings=timings_json(r.get("timings") or {}),
        layouts=layouts,
        p_free=p_free,
        z=z,
        graph=graph,
        session=str(r.get("session", "")),
    )


def predict_result_json(r: Dict[str, Any]) -> PredictResult:
    p = r.get("prediction") or {}
    layouts, z, p_free = _prediction_json(p)
    m = p.get("probability") or {}
    return PredictResult(
        p_free=p_free if p_free is not None else np.zeros((0, 0), np.float32),
        z=z if z is not None else np.zeros((0, 3), np.float32),
        timings=timings_json(r.get("timings") or {}),
        layouts=layouts,
        resolution=float(m.get("resolution", 0.0)),
        origin=_origin_json(m.get("origin")),
    )


def info_json(r: Dict[str, Any]) -> Info:
    lim = r["limits"]
    return Info(
        version=str(r["version"]),
        models=tuple(
            ModelInfo(str(m["name"]), str(m["sha256"]), int(m["bytes"]), str(m["source"]), bool(m["loaded"]))
            for m in r.get("models", [])
        ),
        explore_planners=tuple(r.get("explore_planners", [])),
        navigate_planners=tuple(r.get("navigate_planners", [])),
        limits=Limits(
            int(lim["max_cells"]),
            int(lim["max_predictions"]),
            int(lim["max_body_bytes"]),
            int(lim["max_sessions"]),
            int(lim["max_concurrent"]),
            int(lim["max_queue"]),
            int(lim["session_idle_s"]),
            int(lim["deadline_ms"]),
        ),
    )


def state_json(s: Dict[str, Any]) -> EpisodeState:
    rob = s.get("robot") or {}
    return EpisodeState(
        session=str(s["session"]),
        status=str(s["status"]),
        done=bool(s["done"]),
        steps=int(s["steps"]),
        max_steps=int(s["max_steps"]),
        travel_m=float(s["travel_m"]),
        explored_rate=float(s["explored_rate"]),
        robot=(int(rob.get("x", 0)), int(rob.get("y", 0))),
        reward=float(s["reward"]),
    )


def reset_result_json(r: Dict[str, Any]) -> ResetResult:
    goal = r.get("goal")
    return ResetResult(
        state_json(r["state"]), int(r["width"]), int(r["height"]), float(r["resolution"]),
        start=(int(r["start"]["x"]), int(r["start"]["y"])),
        goal=(int(goal["x"]), int(goal["y"])) if goal else None,
        max_nodes=int(r["max_nodes"]),
    )


def graph_obs_json(o: Dict[str, Any]) -> GraphObservation:
    n, f = int(o["max_nodes"]), int(o["feature_dim"])
    return GraphObservation(
        n_nodes=int(o["n_nodes"]),
        max_nodes=n,
        feature_dim=f,
        node_inputs=np.array(o["node_inputs"], dtype=np.float32).reshape(n, f),
        node_padding_mask=np.array(o["node_padding_mask"], dtype=np.int8),
        edge_mask=np.array(o["edge_mask"], dtype=np.int8).reshape(n, n),
        current_index=int(o["current_index"]),
        current_edge=np.array(o["current_edge"], dtype=np.int64),
        edge_padding_mask=np.array(o["edge_padding_mask"], dtype=np.int8),
        cells=np.array([(c["x"], c["y"]) for c in o.get("cells", [])], dtype=np.int32).reshape(-1, 2),
    )


def observation_json(r: Dict[str, Any]) -> Observation:
    return Observation(
        state=state_json(r["state"]),
        policy=graph_obs_json(r["policy"]) if r.get("policy") else None,
        critic=graph_obs_json(r["critic"]) if r.get("critic") else None,
        belief=grid_out_json(r["belief"]) if r.get("belief") else None,
        label_slot=int(r["label_slot"]) if r.get("label_slot") is not None else None,
        slot_costs=np.array(r["slot_costs"], dtype=np.float32) if r.get("slot_costs") else None,
        trust_region=np.array(r["trust_region"], dtype=bool) if r.get("trust_region") else None,
        rollout_costs=np.array(r["rollout_costs"], dtype=np.float32) if r.get("rollout_costs") else None,
    )
