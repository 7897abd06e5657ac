"""Gymnasium environments over the server's ``Simulator`` service.

:class:`Exploration` -- the learned planner's interface (spec §6.3)
    Observation: a ``Dict`` of the policy's graph tensors from ``Simulator.Observe``:

    ====================  =========================  =======  ======================================
    key                   shape                      dtype    meaning
    ====================  =========================  =======  ======================================
    ``node_inputs``       (max_nodes, feature_dim)   float32  features per node (dx, dy, utility,
                                                              p_free, explored, guidepost)
    ``node_padding_mask`` (max_nodes,)               int8     1 = padding row
    ``edge_mask``         (max_nodes, max_nodes)     int8     1 = no edge
    ``current_index``     (1,)                       int64    the robot's node
    ``current_edge``      (25,)                      int64    node index behind each neighbour slot
    ``edge_padding_mask`` (25,)                      int8     1 = invalid slot
    ====================  =========================  =======  ======================================

    (``max_nodes`` and ``feature_dim`` are read from the server once, at construction: 650 and 6
    for this server.)

    Action: ``Discrete(25)``, a neighbour slot. Valid slots are those with
    ``edge_padding_mask == 0`` (:meth:`Exploration.action_masks` gives them as booleans, the form
    ``sb3_contrib``'s ``MaskablePPO`` reads; ``info["action_mask"]`` holds the same). An invalid
    slot is, by default (``invalid_action="penalise"``), *not* sent to the server: the state is
    kept, the reward is ``invalid_penalty`` (-1.0) and ``info["invalid_action"]`` is True; such
    steps count towards the episode's step limit on the client side so a policy stuck on invalid
    actions is still truncated. With ``invalid_action="raise"`` an :class:`InvalidAction`
    (a ``ValueError``) is raised instead.

    Reward, ``terminated``, ``truncated``: from the step's ``EpisodeState`` (spec §8 rewards as
    the server computes them). ``truncated`` when the status is ``STEP_LIMIT``; ``terminated``
    for every other end (``EXPLORATION_COMPLETE``, ``NO_REACHABLE_FRONTIER``, ...). When the
    server's episode is already over at reset (a small map seen whole from the start;
    ``info["status"]`` says so), the first step returns ``terminated=True`` with reward 0 without
    moving.

:class:`Navigation` -- the same interface for point-goal navigation
    The same spaces, with ``feature_dim`` = 9: the six exploration features, then the unit
    direction from the node to the goal (``goal_dx``, ``goal_dy``; 0 at the goal) and the goal
    distance capped at 78.4 m and divided by it (``goal_dist``). The goal is always one node of
    the graph; the ``guidepost`` column marks the shortest graph path to it; the goal becomes an
    action slot as soon as the robot can move there. Reward ``-0.5 + (D(before) - D(after))/64``
    (+20 at the goal), with ``D`` the true geodesic distance to the goal in cells; ``terminated``
    on ``GOAL_REACHED``. ``info["goal"]`` and ``env.goal`` hold the goal cell (the server's seeded
    pick, or ``reset(options={"goal": (x, y)})``).

Seeds: ``reset(seed=s)`` starts the server's generated map ``map_kind`` (``room``, ``tunnel``,
``outdoor``) with seed ``s`` (the same seed gives the same map and start). Seeds below 1 000 000
are the project's training maps, seeds from 1 000 000 up are held out for evaluation.
``reset()`` without a seed draws one below 1 000 000 from the environment's ``np_random``.
``reset(options=...)`` may override ``map_kind``, ``map`` (an uploaded :class:`Grid` ground
truth), ``start``, ``goal`` (navigation), ``max_steps`` and ``n_predictions`` for that episode.

Sessions idle for longer than the server's ``session_idle_s`` (300 s by default) expire; a step
after that raises :class:`~cogniplan_client.errors.NotFound`.

Known server limitation: the observation holds at most ``max_nodes`` nodes (650 unless the
constructor's ``max_nodes`` says otherwise, up to 4096). With predictions the prediction-augmented
graph is larger and can outgrow 650 even at reset. Late in a large
episode (outdoor maps, > 90 % explored) the graph can outgrow it; the server then answers
``Observe`` and slot steps with ``InvalidArgument`` (field ``session``: "the observation has 655
nodes, more than max_nodes = 650") although the episode is not over. :meth:`Exploration.step`
lets that exception through; it is not turned into an end of episode here.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .client import Client
from .grid import Grid
from .http import HttpClient
from .types import EpisodeState, GraphObservation, Observation

__all__ = ["Exploration", "Navigation", "InvalidAction", "K_SLOTS", "belief_rgb", "register"]

#: Neighbour slots per node (the 5x5 stencil).
K_SLOTS = 25
SyncClient = Union[Client, HttpClient]

_SEED_SPACE = 1_000_000


class InvalidAction(ValueError):
    """An action the current observation does not allow."""


def _connect(client: Union[SyncClient, str, None]) -> Tuple[SyncClient, bool]:
    """A client and whether the environment owns it (and closes it)."""
    if client is None:
        import os

        client = os.environ.get("COGNIPLAN_TARGET", "127.0.0.1:50051")
    if isinstance(client, str):
        if client.startswith(("http://", "https://")):
            return HttpClient(client), True
        return Client(client), True
    if not isinstance(client, (Client, HttpClient)):
        raise TypeError(
            f"the environments need a blocking Client or HttpClient (or an address), got {type(client).__name__}"
            " (Gymnasium's step and reset are not coroutines)"
        )
    return client, False


def belief_rgb(
    belief: Grid,
    robot: Optional[Tuple[int, int]] = None,
    nodes: Optional[np.ndarray] = None,
    trail: Optional[Sequence[Tuple[int, int]]] = None,
    goal: Optional[Tuple[int, int]] = None,
    scale: int = 2,
) -> np.ndarray:
    """An RGB ``uint8`` picture of a belief grid (free white, unknown grey, occupied black) with
    graph ``nodes`` (``(N, 2)`` cells, blue), a ``trail`` of robot cells joined by straight lines
    (orange), the ``goal``
    (green) and the ``robot`` (red disc). Image row ``r`` is grid row ``r`` (as the server's
    pictures); each cell becomes ``scale`` x ``scale`` pixels."""
    img = np.repeat(belief.to_image()[:, :, None], 3, axis=2)
    h, w = belief.shape

    def dot(c: Tuple[int, int], colour: Tuple[int, int, int], r: int) -> None:
        x, y = int(c[0]), int(c[1])
        y0, y1 = max(0, y - r), min(h, y + r + 1)
        x0, x1 = max(0, x - r), min(w, x + r + 1)
        if y0 >= y1 or x0 >= x1:
            return
        yy, xx = np.mgrid[y0:y1, x0:x1]
        m = (yy - y) ** 2 + (xx - x) ** 2 <= r * r
        img[y0:y1, x0:x1][m] = colour

    if nodes is not None:
        for c in np.asarray(nodes).reshape(-1, 2):
            dot((int(c[0]), int(c[1])), (40, 90, 230), 1)
    if trail:
        pts = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
        for a, b in zip(pts[:-1], pts[1:]):  # straight moves: sample each segment per cell
            n = int(np.abs(b - a).max()) + 1
            for t in np.linspace(0.0, 1.0, n + 1):
                x, y = np.rint(a + t * (b - a)).astype(int)
                if 0 <= x < w and 0 <= y < h:
                    img[y, x] = (255, 150, 0)
    if goal is not None:
        dot(goal, (0, 170, 0), 3)
    if robot is not None:
        dot(robot, (220, 0, 0), 3)
    if scale > 1:
        img = np.repeat(np.repeat(img, scale, axis=0), scale, axis=1)
    return np.ascontiguousarray(img)


class _SimEnv(gym.Env[Any, Any]):
    metadata = {"render_modes": ["rgb_array"], "render_fps": 4}
    _task = "explore"

    def __init__(
        self,
        client: Union[SyncClient, str, None],
        map_kind: str,
        max_steps: int,
        n_predictions: int,
        render_mode: Optional[str],
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        if map_kind not in ("room", "tunnel", "outdoor"):
            raise ValueError(f"map_kind must be room, tunnel or outdoor, got {map_kind!r}")
        self.render_mode = render_mode
        self.client, self._owns_client = _connect(client)
        self.map_kind = map_kind
        self.max_steps = int(max_steps)
        self.n_predictions = int(n_predictions)
        #: Node rows of the observations (0 = the server's default, 650; at most 4096).
        self.max_nodes = 0
        self.session: Optional[str] = None
        self.state: Optional[EpisodeState] = None
        self.map_size: Tuple[int, int] = (0, 0)
        self.seed_used: Optional[int] = None
        self._extra_steps = 0
        self._trail: List[Tuple[int, int]] = []
        #: The goal cell of the current episode (navigation), else ``None``.
        self.goal: Optional[Tuple[int, int]] = None

    def _start(self, seed: Optional[int], options: Optional[Dict[str, Any]]) -> EpisodeState:
        super().reset(seed=seed)
        opts = dict(options or {})
        unknown = set(opts) - {"map_kind", "map", "start", "goal", "max_steps", "n_predictions"}
        if unknown:
            raise ValueError(f"unknown reset options {sorted(unknown)}")
        server_seed = int(seed) if seed is not None else int(self.np_random.integers(0, _SEED_SPACE))
        self._end_session()
        upload = opts.get("map")
        r = self.client.simulator.reset(
            "" if upload is not None else opts.get("map_kind", self.map_kind),
            map=upload,
            seed=server_seed,
            task=self._task,
            start=opts.get("start"),
            goal=opts.get("goal"),
            max_steps=int(opts.get("max_steps", self.max_steps)),
            n_predictions=int(opts.get("n_predictions", self.n_predictions)),
            max_nodes=self.max_nodes,
        )
        self.session = r.session
        self.state = r.state
        self.map_size = (r.width, r.height)
        self.seed_used = server_seed
        self._extra_steps = 0
        self._trail = [r.state.robot]
        self.goal = r.goal
        return r.state

    def _end_session(self) -> None:
        if self.session is not None:
            try:
                self.client.simulator.close(self.session)
            except Exception:  # the session may have expired or the server gone; nothing to free
                pass
            self.session = None

    def _need_session(self) -> str:
        if self.session is None or self.state is None:
            raise RuntimeError("call reset() before step()")
        return self.session

    def _base_info(self, st: EpisodeState) -> Dict[str, Any]:
        # (The session id is ``env.session``; it is not in ``info`` because it differs between
        # otherwise identical episodes, and Gymnasium's checker compares infos.)
        return {
            "status": st.status,
            "steps": st.steps,
            "max_steps": st.max_steps,
            "travel_m": st.travel_m,
            "explored_rate": st.explored_rate,
            "robot": st.robot,
            "seed": self.seed_used,
            **({"goal": self.goal} if self._task == "navigate" else {}),
        }

    def close(self) -> None:
        self._end_session()
        if self._owns_client:
            self.client.close()
            self._owns_client = False
        super().close()


class Exploration(_SimEnv):
    """Exploration episodes on the server's simulator with graph observations (see the module
    docs for spaces, rewards and the invalid-action rule).

    ``client``: a :class:`Client` / :class:`HttpClient`, or a target (``"host:port"`` for gRPC,
    ``"http://host:port"`` for HTTP; default ``$COGNIPLAN_TARGET`` or ``127.0.0.1:50051``).
    ``n_predictions`` > 0 puts layout predictions behind each observation (needs the generator
    model on the server). ``max_steps`` 0 = the map's default limit.
    """

    _task = "explore"

    def __init__(
        self,
        client: Union[SyncClient, str, None] = None,
        *,
        map_kind: str = "room",
        max_steps: int = 0,
        n_predictions: int = 0,
        invalid_action: str = "penalise",
        invalid_penalty: float = -1.0,
        render_mode: Optional[str] = None,
        max_nodes: int = 0,
    ) -> None:
        super().__init__(client, map_kind, max_steps, n_predictions, render_mode)
        self.max_nodes = int(max_nodes)
        if invalid_action not in ("penalise", "raise"):
            raise ValueError(f"invalid_action must be 'penalise' or 'raise', got {invalid_action!r}")
        self.invalid_action = invalid_action
        self.invalid_penalty = float(invalid_penalty)
        self.last_observation: Optional[Observation] = None
        self._ended_at_reset_reported = False
        max_nodes, feature_dim = self._probe()
        self.max_nodes = max_nodes
        self.feature_dim = feature_dim
        self.action_space = spaces.Discrete(K_SLOTS)
        self.observation_space = spaces.Dict(
            {
                "node_inputs": spaces.Box(-np.inf, np.inf, (max_nodes, feature_dim), np.float32),
                "node_padding_mask": spaces.MultiBinary(max_nodes),
                "edge_mask": spaces.MultiBinary((max_nodes, max_nodes)),
                "current_index": spaces.Box(0, max_nodes - 1, (1,), np.int64),
                "current_edge": spaces.Box(0, max_nodes - 1, (K_SLOTS,), np.int64),
                "edge_padding_mask": spaces.MultiBinary(K_SLOTS),
            }
        )

    def _probe(self) -> Tuple[int, int]:
        """The server's observation sizes, from one throw-away episode."""
        r = self.client.simulator.reset(self.map_kind, seed=0, task=self._task, max_steps=1, max_nodes=self.max_nodes)
        try:
            o = self.client.simulator.observe(r.session).require_policy()
        finally:
            self.client.simulator.close(r.session)
        if len(o.current_edge) != K_SLOTS:
            raise RuntimeError(f"the server's observation has {len(o.current_edge)} slots, expected {K_SLOTS}")
        return o.max_nodes, o.feature_dim

    @staticmethod
    def tensors(p: GraphObservation) -> Dict[str, np.ndarray]:
        """The observation dict of a :class:`GraphObservation`."""
        return {
            "node_inputs": p.node_inputs.astype(np.float32),  # copies: callers keep what they get
            "node_padding_mask": p.node_padding_mask.astype(np.int8),
            "edge_mask": p.edge_mask.astype(np.int8),
            "current_index": np.array([p.current_index], dtype=np.int64),
            "current_edge": p.current_edge.astype(np.int64),
            "edge_padding_mask": p.edge_padding_mask.astype(np.int8),
        }

    def _observe(self) -> Observation:
        o = self.client.simulator.observe(self._need_session())
        if o.require_policy().max_nodes != self.max_nodes or o.require_policy().feature_dim != self.feature_dim:
            raise RuntimeError(
                f"observation size changed: {o.require_policy().max_nodes}x{o.require_policy().feature_dim}, "
                f"expected {self.max_nodes}x{self.feature_dim}"
            )
        self.last_observation = o
        return o

    def action_masks(self) -> np.ndarray:
        """``(25,)`` bool: which slots are valid actions now."""
        if self.last_observation is None:
            return np.zeros(K_SLOTS, dtype=bool)
        return np.asarray(self.last_observation.require_policy().edge_padding_mask == 0, dtype=bool)

    def _info(self, st: EpisodeState) -> Dict[str, Any]:
        info = self._base_info(st)
        info["action_mask"] = self.action_masks()
        if self.last_observation is not None:
            info["n_nodes"] = self.last_observation.require_policy().n_nodes
        return info

    def reset(
        self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None
    ) -> Tuple[Dict[str, np.ndarray], Dict[str, Any]]:
        st = self._start(seed, options)
        self._ended_at_reset_reported = False
        o = self._observe()
        return self.tensors(o.require_policy()), self._info(st)

    def step(self, action: Any) -> Tuple[Dict[str, np.ndarray], float, bool, bool, Dict[str, Any]]:
        session = self._need_session()
        assert self.state is not None and self.last_observation is not None
        if self.state.done:
            if self.state.steps == 0 and not self._ended_at_reset_reported:
                # The map was fully seen from the start: the episode is over before any move.
                self._ended_at_reset_reported = True
                st = self.state
                info = self._info(st)
                info["invalid_action"] = False
                return self.tensors(self.last_observation.require_policy()), 0.0, st.terminated, st.truncated, info
            raise RuntimeError(f"the episode has ended ({self.state.status}); call reset()")
        slot = int(np.asarray(action).reshape(()))
        mask = self.action_masks()
        if not (0 <= slot < K_SLOTS and mask[slot]):
            valid = np.flatnonzero(mask).tolist()
            if self.invalid_action == "raise":
                raise InvalidAction(f"slot {slot} is not a valid action now; valid slots: {valid}")
            self._extra_steps += 1
            st = self.state
            truncated = st.max_steps > 0 and st.steps + self._extra_steps >= st.max_steps
            info = self._info(st)
            info["invalid_action"] = True
            return self.tensors(self.last_observation.require_policy()), self.invalid_penalty, False, bool(truncated), info
        # A slot the mask allows but the server refuses is an inconsistency in the server: its
        # InvalidArgument propagates rather than being counted as the agent's mistake.
        st = self.client.simulator.step(session, slot=slot)
        self.state = st
        self._trail.append(st.robot)
        o = self._observe()
        info = self._info(st)
        info["invalid_action"] = False
        truncated = st.truncated or (
            not st.done and st.max_steps > 0 and st.steps + self._extra_steps >= st.max_steps
        )
        return self.tensors(o.require_policy()), float(st.reward), st.terminated, bool(truncated), info

    def render(self) -> Optional[np.ndarray]:
        """The belief (``Observe(belief=True)``) with the graph nodes, the trajectory and the
        robot, as an RGB array (``render_mode="rgb_array"``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without render_mode; make the env with render_mode='rgb_array'")
            return None
        o = self.client.simulator.observe(self._need_session(), belief=True)
        assert o.belief is not None
        n = o.require_policy().n_nodes
        return belief_rgb(
            o.belief, robot=o.state.robot, nodes=o.require_policy().cells[:n], trail=self._trail, goal=self.goal
        )


class Navigation(Exploration):
    """Point-goal navigation episodes on the server's simulator with graph observations: the
    :class:`Exploration` interface with 9 features per node (see the module docs). ``render()``
    also draws the goal (green)."""

    _task = "navigate"


def register() -> None:
    """Registers ``cogniplan/Exploration-v0`` and ``cogniplan/Navigation-v0`` with Gymnasium
    (``gymnasium.make("cogniplan/Exploration-v0", client="127.0.0.1:50051")``)."""
    for name, cls in (("Exploration-v0", "Exploration"), ("Navigation-v0", "Navigation")):
        env_id = f"cogniplan/{name}"
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"cogniplan_client.envs:{cls}")
