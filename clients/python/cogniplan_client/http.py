"""The HTTP/JSON client (``requests``): the ``/v1/...`` routes, with the same methods and results
as the gRPC clients, plus ``/healthz``, ``/readyz``, ``/metrics`` and ``/openapi.json``.

::

    with HttpClient("http://127.0.0.1:8080") as c:
        r = c.plan(grid, (12.2, 8.6), planner="nearest")
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple

import requests

from . import _wire as w
from .errors import (
    ClientClosed,
    CogniplanError,
    DeadlineExceeded,
    InvalidArgument,
    NotFound,
    ServerUnreachable,
    from_http,
)
from .grid import GridLike
from .types import EpisodeState, Info, Observation, PlanResult, PredictResult, ResetResult

__all__ = ["HttpClient", "HttpPlanStream", "HttpSimulatorClient", "DEFAULT_HTTP_URL"]

DEFAULT_HTTP_URL = "http://127.0.0.1:8080"


class HttpClient:
    """Client of the HTTP/JSON front end. ``url`` is the server's base URL; ``timeout`` (seconds)
    bounds each request on the client side; ``session`` an optional ``requests.Session``."""

    def __init__(
        self,
        url: str = DEFAULT_HTTP_URL,
        *,
        timeout: Optional[float] = 120.0,
        session: Optional[requests.Session] = None,
    ) -> None:
        if "://" not in url:
            url = "http://" + url
        self.url = url.rstrip("/")
        self.timeout = timeout
        self._http = session or requests.Session()
        self._closed = False
        #: The simulator routes: ``reset``, ``step``, ``observe``, ``close``.
        self.simulator = HttpSimulatorClient(self)

    # ------------------------------------------------------------------------ plumbing

    def _request(self, method: str, path: str, body: Optional[Dict[str, Any]] = None) -> requests.Response:
        if self._closed:
            raise ClientClosed(f"this client of {self.url} is closed; make a new one")
        try:
            return self._http.request(method, self.url + path, json=body, timeout=self.timeout)
        except requests.exceptions.InvalidJSONError as e:
            raise InvalidArgument(f"the request cannot be sent as JSON (NaN or infinity in a number?): {e}") from e
        except requests.ConnectionError as e:
            raise ServerUnreachable(f"cannot reach the cogniplan HTTP server at {self.url}: {e}") from e
        except requests.Timeout as e:
            raise DeadlineExceeded(f"{method} {path}: no answer from {self.url} within {self.timeout} s") from e

    def _json(self, method: str, path: str, body: Optional[Dict[str, Any]] = None) -> Any:
        resp = self._request(method, path, body)
        if resp.status_code != 200:
            try:
                payload = resp.json()
            except ValueError:
                payload = None
            if resp.status_code == 404 and not isinstance(payload, dict):
                # Not a session the server lost (that answer has a JSON body): no such route.
                raise NotFound(
                    f"{method} {self.url}{path}: HTTP 404, no such route; give the server's base URL "
                    "(e.g. http://127.0.0.1:8080, without /v1)",
                    http_status=404,
                )
            raise from_http(resp.status_code, payload, resp.text)
        try:
            return resp.json()
        except ValueError as e:
            raise CogniplanError(f"{method} {path}: the server's answer is not JSON: {resp.text[:200]!r}") from e

    def close(self) -> None:
        """Closes the connection pool; later calls raise :class:`ClientClosed` (as the gRPC
        clients' do)."""
        self._closed = True
        self._http.close()

    def __enter__(self) -> "HttpClient":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    # ------------------------------------------------------------------------ service

    def healthz(self) -> bool:
        """Liveness: whether the process answers ``/healthz`` with 200."""
        return self._request("GET", "/healthz").status_code == 200

    def readyz(self) -> Tuple[bool, str]:
        """Readiness (the models are loaded): ``(ready, the server's text)``."""
        r = self._request("GET", "/readyz")
        return r.status_code == 200, r.text.strip()

    def metrics(self) -> str:
        """The Prometheus metrics text."""
        r = self._request("GET", "/metrics")
        if r.status_code != 200:
            raise from_http(r.status_code, None, r.text)
        return r.text

    def openapi(self) -> Dict[str, Any]:
        """The OpenAPI document."""
        return self._json("GET", "/openapi.json")  # type: ignore[no-any-return]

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
        """One planning decision (see :meth:`cogniplan_client.Client.plan`)."""
        body = w.plan_request_json(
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
        return w.plan_result_json(self._json("POST", "/v1/plan", body))

    def predict(
        self, grid: GridLike, pose: w.PoseLike, *, n_predictions: int = 0, layouts: bool = False, png: bool = False
    ) -> PredictResult:
        """Layout prediction only (see :meth:`cogniplan_client.Client.predict`)."""
        body = w.predict_request_json(grid, pose, n_predictions=n_predictions, layouts=layouts, png=png)
        return w.predict_result_json(self._json("POST", "/v1/predict", body))

    def info(self) -> Info:
        return w.info_json(self._json("GET", "/v1/info"))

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
    ) -> "HttpPlanStream":
        """A robot's planning loop over ``/v1/streams`` (see :class:`HttpPlanStream`)."""
        w.check_stream_options(task, goal, n_predictions, deadline_ms, goal_tolerance, robot_radius)
        return HttpPlanStream(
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


class HttpPlanStream:
    """A planning stream over HTTP: the first :meth:`step` opens it (``POST /v1/streams``), later
    ones post to ``/v1/streams/{session}``, :meth:`close` deletes it. Unlike a gRPC stream, a
    failed step leaves the session open on the server, so the loop may go on after an error.
    Sessions idle for the server's ``session_idle_s`` expire (:class:`NotFound` afterwards)."""

    def __init__(self, client: HttpClient, opts: Dict[str, Any], goal: Optional[w.PointLike]) -> None:
        self._client = client
        self._opts = opts
        self.goal = goal
        self._closed = False
        #: The server's session id (known after the first step).
        self.session: str = ""

    @property
    def closed(self) -> bool:
        return self._closed

    def step(self, grid: GridLike, pose: w.PoseLike, goal: Optional[w.PointLike] = None) -> PlanResult:
        if self._closed:
            raise CogniplanError("this plan stream is closed; open a new one with HttpClient.stream()")
        g = goal if goal is not None else self.goal
        body = w.plan_request_json(grid, pose, goal=g, **self._opts)
        path = f"/v1/streams/{self.session}" if self.session else "/v1/streams"
        r = w.plan_result_json(self._client._json("POST", path, body))
        self.session = r.session
        return r

    def close(self) -> None:
        """Deletes the session on the server (if one was opened)."""
        if self._closed:
            return
        self._closed = True
        if self.session:
            try:
                self._client._json("DELETE", f"/v1/streams/{self.session}")
            except ServerUnreachable:
                pass

    def __enter__(self) -> "HttpPlanStream":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()


class HttpSimulatorClient:
    """The ``/v1/simulator/...`` routes (see :class:`~cogniplan_client.client.SimulatorClient`)."""

    def __init__(self, client: HttpClient) -> None:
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
        body = w.reset_request_json(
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
        return w.reset_result_json(self._c._json("POST", "/v1/simulator/reset", body))

    def step(
        self,
        session: str,
        *,
        slot: Optional[int] = None,
        waypoint: Optional[w.CellLike] = None,
        planner: Optional[str] = None,
    ) -> EpisodeState:
        w._check_one_action(slot, waypoint, planner)
        body = w.step_request_json(session, slot=slot, waypoint=waypoint, planner=planner)
        return w.state_json(self._c._json("POST", "/v1/simulator/step", body)["state"])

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
        body = w.observe_fields(
            session, critic, belief, label, costs, trust_region, rollout, rollout_slots, rollout_steps
        )
        return w.observation_json(self._c._json("POST", "/v1/simulator/observe", body))

    def close(self, session: str) -> bool:
        return bool(self._c._json("POST", "/v1/simulator/close", {"session": session})["closed"])
