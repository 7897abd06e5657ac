"""The asyncio gRPC client (``grpc.aio``): the same operations and results as
:class:`~cogniplan_client.client.Client`, as coroutines.

::

    async with AsyncClient("127.0.0.1:50051") as c:
        r = await c.plan(grid, (12.2, 8.6))
        async with c.stream(planner="nearest") as s:
            r = await s.step(grid, pose)
        ep = await c.simulator.reset("room", seed=1)
"""

from __future__ import annotations

import asyncio
from typing import Any, Awaitable, Callable, Dict, Optional, Sequence, Tuple, TypeVar

import grpc
import grpc.aio

from . import _wire as w
from ._proto import planner_pb2 as pb
from ._proto import planner_pb2_grpc as pbg
from .client import DEFAULT_GRPC_TARGET, channel_options
from .errors import ClientClosed, CogniplanError, DeadlineExceeded, ServerUnreachable, from_grpc
from .grid import GridLike
from .types import EpisodeState, Info, Observation, PlanResult, PredictResult, ResetResult

__all__ = ["AsyncClient", "AsyncPlanStream", "AsyncSimulatorClient"]

T = TypeVar("T")


class AsyncClient:
    """asyncio gRPC client of the ``Planner`` and ``Simulator`` services (see :class:`Client`
    for the arguments). Create and use it inside one running event loop."""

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
            self._channel = grpc.aio.secure_channel(target, credentials, options=opts)
        else:
            self._channel = grpc.aio.insecure_channel(target, options=opts)
        self._planner = pbg.PlannerStub(self._channel)  # type: ignore[no-untyped-call]
        self._sim = pbg.SimulatorStub(self._channel)  # type: ignore[no-untyped-call]
        self._closed = False
        #: The ``Simulator`` service: ``reset``, ``step``, ``observe``, ``close``.
        self.simulator = AsyncSimulatorClient(self)

    def _check_open(self) -> None:
        if self._closed:
            raise ClientClosed(f"this client of {self.target} is closed; make a new one")

    async def _call(self, method: Callable[..., Awaitable[T]], request: Any) -> T:
        self._check_open()
        try:
            return await method(request, timeout=self.timeout)
        except grpc.aio.AioRpcError as e:
            raise from_grpc(e, self.target) from e

    async def wait_ready(self, timeout: float = 10.0) -> None:
        """Waits until the channel is connected; :class:`ServerUnreachable` after ``timeout``."""
        try:
            await asyncio.wait_for(self._channel.channel_ready(), timeout)
        except asyncio.TimeoutError:
            raise ServerUnreachable(f"no cogniplan gRPC server answered at {self.target} within {timeout} s") from None

    async def close(self) -> None:
        """Closes the channel; later calls raise :class:`ClientClosed`."""
        self._closed = True
        await self._channel.close()

    async def __aenter__(self) -> "AsyncClient":
        return self

    async def __aexit__(self, *exc: Any) -> None:
        await self.close()

    async def plan(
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
        """One planning decision (see :meth:`Client.plan`)."""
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
        return w.plan_result_pb(await self._call(self._planner.Plan, req))

    async def predict(
        self, grid: GridLike, pose: w.PoseLike, *, n_predictions: int = 0, layouts: bool = False, png: bool = False
    ) -> PredictResult:
        """Layout prediction only (see :meth:`Client.predict`)."""
        req = w.predict_request_pb(grid, pose, n_predictions=n_predictions, layouts=layouts, png=png)
        return w.predict_result_pb(await self._call(self._planner.Predict, req))

    async def info(self) -> Info:
        return w.info_pb(await self._call(self._planner.Info, pb.InfoRequest()))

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
    ) -> "AsyncPlanStream":
        """A robot's planning loop on one ``StreamPlan`` call (``async with``)."""
        w.check_stream_options(task, goal, n_predictions, deadline_ms, goal_tolerance, robot_radius)
        return AsyncPlanStream(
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


class AsyncPlanStream:
    """The asyncio form of :class:`~cogniplan_client.client.PlanStream` (same rules: the first
    step fixes task, planner and anchor; an error ends the stream; a step waits at most the
    client's ``timeout``). A step cancelled by its caller (``asyncio.wait_for``, a task's
    cancel) cancels the stream too: the server's answer to it could no longer be told apart
    from the next one's."""

    def __init__(self, client: AsyncClient, opts: Dict[str, Any], goal: Optional[w.PointLike]) -> None:
        self._client = client
        self._opts = opts
        self.goal = goal
        self._call: Any = None
        self._closed = False
        self._lock = asyncio.Lock()
        self.session: str = ""

    @property
    def closed(self) -> bool:
        return self._closed

    async def step(self, grid: GridLike, pose: w.PoseLike, goal: Optional[w.PointLike] = None) -> PlanResult:
        async with self._lock:
            if self._closed:
                raise CogniplanError("this plan stream is closed; open a new one with AsyncClient.stream()")
            self._client._check_open()
            g = goal if goal is not None else self.goal
            req = w.plan_request_pb(grid, pose, goal=g, **self._opts)
            if self._call is None:
                self._call = self._client._planner.StreamPlan()
            timeout = self._client.timeout
            try:
                resp = await asyncio.wait_for(self._exchange(req), timeout)
            except asyncio.TimeoutError:
                self._abandon()
                raise DeadlineExceeded(
                    f"no decision from {self._client.target} within {timeout} s (the client's timeout); "
                    "the stream was cancelled"
                ) from None
            except asyncio.CancelledError:
                self._abandon()
                raise
            except grpc.aio.AioRpcError as e:
                self._closed = True
                raise from_grpc(e, self._client.target) from e
            except asyncio.InvalidStateError:
                # Writing to a call the server already ended: report its status.
                self._closed = True
                raise await self._ended() from None
            if resp is grpc.aio.EOF:
                self._closed = True
                raise await self._ended()
            r = w.plan_result_pb(resp)
            self.session = r.session
            return r

    async def _exchange(self, req: pb.PlanRequest) -> Any:
        await self._call.write(req)
        return await self._call.read()

    def _abandon(self) -> None:
        self._closed = True
        self._call.cancel()

    async def _ended(self) -> CogniplanError:
        code = await self._call.code()
        details = await self._call.details()
        if code == grpc.StatusCode.OK:
            return CogniplanError("the server ended the plan stream")

        class _E:
            def code(self) -> Any:
                return code

            def details(self) -> Any:
                return details

        return from_grpc(_E(), self._client.target)

    async def close(self) -> None:
        async with self._lock:
            if self._closed:
                return
            self._closed = True
            if self._call is None:
                return
            try:
                await self._call.done_writing()
                while await self._call.read() is not grpc.aio.EOF:
                    pass
            except (grpc.aio.AioRpcError, asyncio.InvalidStateError):
                pass

    async def __aenter__(self) -> "AsyncPlanStream":
        return self

    async def __aexit__(self, *exc: Any) -> None:
        await self.close()


class AsyncSimulatorClient:
    """The ``Simulator`` service over an :class:`AsyncClient`'s channel (see
    :class:`~cogniplan_client.client.SimulatorClient`)."""

    def __init__(self, client: AsyncClient) -> None:
        self._c = client

    async def reset(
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
        return w.reset_result_pb(await self._c._call(self._c._sim.Reset, req))

    async def step(
        self,
        session: str,
        *,
        slot: Optional[int] = None,
        waypoint: Optional[w.CellLike] = None,
        planner: Optional[str] = None,
    ) -> EpisodeState:
        w._check_one_action(slot, waypoint, planner)
        req = w.step_request_pb(session, slot=slot, waypoint=waypoint, planner=planner)
        return w.state_pb((await self._c._call(self._c._sim.Step, req)).state)

    async def observe(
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
        fields = w.observe_fields(
            session, critic, belief, label, costs, trust_region, rollout, rollout_slots, rollout_steps
        )
        req = pb.ObserveRequest(**fields)
        return w.observation_pb(await self._c._call(self._c._sim.Observe, req))

    async def close(self, session: str) -> bool:
        return bool((await self._c._call(self._c._sim.Close, pb.CloseRequest(session=session))).closed)
