"""The synchronous gRPC client.

::

    from cogniplan_client import Client, Grid

    with Client("127.0.0.1:50051") as c:
        grid = Grid.from_png("belief.png", resolution=0.4)
        r = c.plan(grid, pose=(12.2, 8.6))
        print(r.status, r.waypoint, r.timings.total_ms)

        with c.stream(task="explore", planner="utility") as s:   # a robot's loop
            while True:
                r = s.step(current_grid(), current_pose())
                if not r.moving:
                    break
                drive_to(r.waypoint)

        ep = c.simulator.reset(map_kind="room", seed=3)           # a simulated episode
        obs = c.simulator.observe(ep.session)
        st = c.simulator.step(ep.session, slot=int(obs.policy.valid_slots()[0]))
        c.simulator.close(ep.session)

Server errors raise :class:`~cogniplan_client.errors.CogniplanError` subclasses; a server that
does not answer raises :class:`~cogniplan_client.errors.ServerUnreachable`.
"""

from __future__ import annotations

import queue
import threading
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, TypeVar

import grpc

from . import _wire as w
from ._proto import planner_pb2 as pb
from ._proto import planner_pb2_grpc as pbg
from .errors import ClientClosed, CogniplanError, DeadlineExceeded, from_grpc
from .grid import GridLike
from .types import EpisodeState, Info, Observation, PlanResult, PredictResult, ResetResult

__all__ = ["Client", "PlanStream", "SimulatorClient", "DEFAULT_GRPC_TARGET", "channel_options"]

DEFAULT_GRPC_TARGET = "127.0.0.1:50051"
T = TypeVar("T")


def channel_options(extra: Optional[Sequence[Tuple[str, Any]]] = None) -> List[Tuple[str, Any]]:
    """gRPC channel options: no client-side message size limits (the server enforces its own
    ``max_body_bytes``; gRPC's 4 MiB default would refuse large grids and predictions)."""
    return [
        ("grpc.max_receive_message_length", -1),
        ("grpc.max_send_message_length", -1),
        *(extra or []),
    ]


class Client:
    """Blocking gRPC client of the ``cogniplan.v1`` ``Planner`` and ``Simulator`` services.

    ``target`` is ``host:port``; ``timeout`` (seconds) bounds each call on the client side
    (``None``: no bound; the server's own deadline still applies to planning calls);
    ``credentials`` makes a TLS channel (``grpc.ssl_channel_credentials()``).
    """

    def __init__(
        self,
        target: str = DEFAULT_GRPC_TARGET,
        *,
        timeout: Optional[float] = 120.0,
        credentials: Optional[grpc.ChannelCredentials] = None,
        options: Optional[Sequence[Tuple[str, Any]]] = None,
    ) -> None:
        self.target = target
        self.timeout = timeout
        opts = channel_options(options)
        if credentials is not None:
            self._channel = grpc.secure_channel(target, credentials, options=opts)
        else:
            self._channel = grpc.insecure_channel(target, options=opts)
        self._planner = pbg.PlannerStub(self._channel)  # type: ignore[no-untyped-call]
        self._sim = pbg.SimulatorStub(self._channel)  # type: ignore[no-untyped-call]
        self._closed = False
        #: The ``Simulator`` service: ``reset``, ``step``, ``observe``, ``close``.
        self.simulator = SimulatorClient(self)

    # ------------------------------------------------------------------------ plumbing

    def _check_open(self) -> None:
        if self._closed:
            raise ClientClosed(f"this client of {self.target} is closed; make a new one")

    def _call(self, method: Callable[..., T], request: Any) -> T:
        self._check_open()
        try:
            return method(request, timeout=self.timeout)
        except grpc.RpcError as e:
            raise from_grpc(e, self.target) from e

    def wait_ready(self, timeout: float = 10.0) -> None:
        """Blocks until the channel is connected; :class:`ServerUnreachable` after ``timeout``."""
        try:
            grpc.channel_ready_future(self._channel).result(timeout=timeout)
        except grpc.FutureTimeoutError:
            from .errors import ServerUnreachable

            raise ServerUnreachable(f"no cogniplan gRPC server answered at {self.target} within {timeout} s") from None

    def close(self) -> None:
        """Closes the channel; later calls raise :class:`ClientClosed`."""
        self._closed = True
        self._channel.close()

    def __enter__(self) -> "Client":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ----------------------------------------------------------------------- planner

    def plan(
        self,
        grid: GridLike,
        pose: w.PoseLike,
        *,
        task: str = "explore",
        goal: Optional[w.PointLike] = None,
        planner: str = "",
        n_predictions: int = 0,
        predictions: bool = False,
        probability: bool = False,
        graph: bool = False,
        deadline_ms: int = 0,
        goal_tolerance: float = 0.0,
        robot_radius: float = 0.0,
        png: bool = False,
    ) -> PlanResult:
        """One planning decision on a partial grid.

        ``pose`` is ``(x, y[, yaw])`` in metres; ``task`` "explore" or "navigate" (then ``goal``
        ``(x, y)`` is required); ``planner`` one of :meth:`info`'s planners ("" = the task's
        default); ``n_predictions`` layout predictions (0..7, needs the generator model);
        ``predictions`` / ``probability`` / ``graph`` ask for the layouts, P(free) and the
        planning graph in the result (the first two need ``n_predictions`` >= 1: the server
        refuses them with 0 as ``InvalidArgument`` on ``extras.predictions`` or
        ``extras.probability``); ``deadline_ms`` the server-side deadline (0 = default);
        ``goal_tolerance`` (navigation, metres): ``GOAL_REACHED`` once the pose is that close to
        the goal with no known obstacle on the line between them (0 = only in the goal's cell, which a real robot stopping near its waypoints may
        never hit); ``robot_radius`` (metres, 0 = a point robot): the server plans on the grid
        with known obstacles grown by it (cells whose centre is within the radius plus half a
        cell of a known occupied cell's centre), so waypoints keep about that clearance from
        walls' edges; predicted walls are not grown; ``png`` has the server send layouts and P(free) as PNGs, decoded here into the
        same arrays (P(free) to within 1/510): 0.8 MB instead of 251 MB of JSON for four layouts on
        a 4000x4000 grid."""
        req = w.plan_request_pb(
            grid,
            pose,
            task=task,
            goal=goal,
            planner=planner,
            n_predictions=n_predictions,
            predictions=predictions,
            probability=probability,
            graph=graph,
            deadline_ms=deadline_ms,
            goal_tolerance=goal_tolerance,
            robot_radius=robot_radius,
            png=png,
        )
        return w.plan_result_pb(self._call(self._planner.Plan, req))

    def predict(
        self, grid: GridLike, pose: w.PoseLike, *, n_predictions: int = 0, layouts: bool = False, png: bool = False
    ) -> PredictResult:
        """Layout prediction only: P(free) (and each layout with ``layouts=True``);
        ``n_predictions`` 1..7 (0 = 4); ``png`` as in :meth:`plan`. Raises :class:`Unavailable`
        without the generator model."""
        req = w.predict_request_pb(grid, pose, n_predictions=n_predictions, layouts=layouts, png=png)
        return w.predict_result_pb(self._call(self._planner.Predict, req))

    def info(self) -> Info:
        """Version, models, planners and limits."""
        return w.info_pb(self._call(self._planner.Info, pb.InfoRequest()))

    def stream(
        self,
        *,
        task: str = "explore",
        planner: str = "",
        goal: Optional[w.PointLike] = None,
        n_predictions: int = 0,
        predictions: bool = False,
        probability: bool = False,
        graph: bool = False,
        deadline_ms: int = 0,
        goal_tolerance: float = 0.0,
        robot_radius: float = 0.0,
        png: bool = False,
    ) -> "PlanStream":
        """A robot's planning loop on one ``StreamPlan`` call (the server keeps the robot's
        incremental graph between steps). Use as a context manager; see :class:`PlanStream`."""
        w.check_stream_options(task, goal, n_predictions, deadline_ms, goal_tolerance, robot_radius)
        return PlanStream(
            self,
            dict(
                task=task,
                planner=planner,
                n_predictions=n_predictions,
                predictions=predictions,
                probability=probability,
                graph=graph,
                deadline_ms=deadline_ms,
                goal_tolerance=goal_tolerance,
                robot_radius=robot_radius,
                png=png,
            ),
            goal,
        )


_END = object()


class PlanStream:
    """One robot's loop on a gRPC ``StreamPlan`` call: :meth:`step` sends the current grid and
    pose and returns the decision. The first step fixes the task, planner and lattice anchor;
    later grids must keep the first one's size, resolution and origin.

    The server ends a gRPC stream at the first error (its session and graph are dropped): after an
    exception from :meth:`step` this object is closed and a new stream must be opened. (The HTTP
    client's streams survive errors; see :class:`~cogniplan_client.http.HttpPlanStream`.)

    Each step waits at most the client's ``timeout`` for its decision; past it the stream is
    cancelled and :class:`DeadlineExceeded` raised (a robot's loop is never held by a server
    that stopped answering).
    """

    def __init__(self, client: Client, opts: Dict[str, Any], goal: Optional[w.PointLike]) -> None:
        self._client = client
        self._opts = opts
        self.goal = goal
        self._q: "queue.Queue[Any]" = queue.Queue()
        self._call: Any = None
        # Responses (or the call's error, then _END) as a reader thread receives them.
        self._answers: "queue.Queue[Any]" = queue.Queue()
        self._reader: Optional[threading.Thread] = None
        self._closed = False
        self._lock = threading.Lock()
        #: The server's session id (known after the first step).
        self.session: str = ""

    @property
    def closed(self) -> bool:
        return self._closed

    def step(self, grid: GridLike, pose: w.PoseLike, goal: Optional[w.PointLike] = None) -> PlanResult:
        """Sends one grid + pose (+ goal, default the stream's) and returns the decision."""
        with self._lock:
            if self._closed:
                raise CogniplanError("this plan stream is closed; open a new one with Client.stream()")
            self._client._check_open()
            g = goal if goal is not None else self.goal
            req = w.plan_request_pb(grid, pose, goal=g, **self._opts)
            if self._call is None:
                self._call = self._client._planner.StreamPlan(iter(self._q.get, _END))
                self._reader = threading.Thread(target=self._read, name="cogniplan-stream", daemon=True)
                self._reader.start()
            self._q.put(req)
            timeout = self._client.timeout
            try:
                answer = self._answers.get(timeout=timeout)
            except queue.Empty:
                self._finish()
                self._call.cancel()
                raise DeadlineExceeded(
                    f"no decision from {self._client.target} within {timeout} s (the client's timeout); "
                    "the stream was cancelled"
                ) from None
            if answer is _END:
                self._finish()
                raise CogniplanError("the server ended the plan stream")
            if isinstance(answer, grpc.RpcError):
                self._finish()
                raise from_grpc(answer, self._client.target) from answer
            r = w.plan_result_pb(answer)
            self.session = r.session
            return r

    def _read(self) -> None:
        try:
            for resp in self._call:
                self._answers.put(resp)
        except grpc.RpcError as e:
            self._answers.put(e)
        finally:
            self._answers.put(_END)  # whatever ended the call, a waiting step() learns it

    def _finish(self) -> None:
        self._closed = True
        self._q.put(_END)  # ends the request iterator gRPC reads on its own thread

    def close(self) -> None:
        """Half-closes the stream (the server then drops the session) and waits for its end
        (at most the client's timeout)."""
        with self._lock:
            if self._closed:
                return
            self._finish()
            if self._reader is not None:
                self._reader.join(self._client.timeout)
                if self._reader.is_alive():
                    self._call.cancel()

    def __enter__(self) -> "PlanStream":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class SimulatorClient:
    """The ``Simulator`` service over a :class:`Client`'s channel."""

    def __init__(self, client: Client) -> None:
        self._c = client

    def reset(
        self,
        map_kind: str = "",
        *,
        map: Optional[GridLike] = None,
        seed: int = 0,
        task: str = "explore",
        start: Optional[w.CellLike] = None,
        goal: Optional[w.CellLike] = None,
        max_steps: int = 0,
        n_predictions: int = 0,
        max_nodes: int = 0,
    ) -> ResetResult:
        """Starts an episode on a generated map (``map_kind`` "room", "tunnel", "outdoor", seeded
        by ``seed``) or an uploaded ground truth ``map``; ``start``/``goal`` cells ``(x, y)``
        (default: seeded random free cells); ``max_steps`` 0 = the map's default; ``max_nodes`` = node rows of the observations
        (0 = 650, at most 4096)."""
        req = w.reset_request_pb(
            map_kind=map_kind,
            map=map,
            seed=seed,
            task=task,
            start=start,
            goal=goal,
            max_steps=max_steps,
            n_predictions=n_predictions,
            max_nodes=max_nodes,
        )
        return w.reset_result_pb(self._c._call(self._c._sim.Reset, req))

    def step(
        self,
        session: str,
        *,
        slot: Optional[int] = None,
        waypoint: Optional[w.CellLike] = None,
        planner: Optional[str] = None,
    ) -> EpisodeState:
        """One action, exactly one of: ``slot`` (an index into the observation's 25 neighbour
        slots), ``waypoint`` (a belief-graph neighbour cell ``(x, y)``), ``planner`` (a planner decides:
        built-in, or model-backed such as ``"cogniplan"`` when the server has its models)."""
        w._check_one_action(slot, waypoint, planner)
        req = w.step_request_pb(session, slot=slot, waypoint=waypoint, planner=planner)
        return w.state_pb(self._c._call(self._c._sim.Step, req).state)

    def observe(
        self,
        session: str,
        *,
        critic: bool = False,
        belief: bool = False,
        label: str = "",
        costs: bool = False,
        trust_region: bool = False,
        rollout: str = "",
        rollout_slots: Optional[Sequence[int]] = None,
        rollout_steps: int = 0,
    ) -> Observation:
        """The policy's graph observation (and the privileged critic's, and the belief grid).
        Navigation observations have 9 features per node (the exploration ones plus the goal
        direction and capped distance) and the goal as one of their nodes. ``label``: a planner
        (built-in, or ``"oracle"``, the privileged expert that sees the ground truth) whose slot
        for this state comes back as ``label_slot``, without moving (imitation-learning labels).
        ``costs`` (navigation only): ``slot_costs``, each slot's privileged cost-to-go in metres
        (the step plus the true shortest distance on to the goal), targets that accept every
        equally short step. ``trust_region`` (navigation with predictions): ``trust_region``, per
        slot whether ``cogniplan`` may take it (its route priced no dearer than ``risk+astar``'s).
        ``rollout`` (navigation): a planner; ``rollout_costs``, per slot of ``rollout_slots`` (every
        valid slot when not given) the travel in metres of taking it and then following that
        planner to the end (at most ``rollout_steps`` steps when > 0, then the true distance left is
        added), on a copy of the episode (the session does not move)."""
        fields = w.observe_fields(
            session, critic, belief, label, costs, trust_region, rollout, rollout_slots, rollout_steps
        )
        req = pb.ObserveRequest(**fields)
        return w.observation_pb(self._c._call(self._c._sim.Observe, req))

    def close(self, session: str) -> bool:
        """Ends a session; whether it existed."""
        return bool(self._c._call(self._c._sim.Close, pb.CloseRequest(session=session)).closed)
