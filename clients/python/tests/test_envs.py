"""The Gymnasium environments against a real server."""

from __future__ import annotations

import warnings
from typing import Iterator

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import cogniplan_client as cc
from cogniplan_client.envs import Exploration, InvalidAction, Navigation, register

from .conftest import Server


@pytest.fixture()
def env(server: Server) -> Iterator[Exploration]:
    e = Exploration(server.grpc, map_kind="room", render_mode="rgb_array")
    yield e
    e.close()


def test_spaces_match_the_server(env: Exploration) -> None:
    obs, info = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    assert env.action_space == gym.spaces.Discrete(25)
    assert obs["node_inputs"].shape == (env.max_nodes, env.feature_dim) == (650, 6)
    assert obs["edge_mask"].shape == (650, 650)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.shape == (25,)
    assert np.array_equal(mask, obs["edge_padding_mask"] == 0)
    assert np.array_equal(info["action_mask"], mask) and mask.any()
    assert info["status"] == "MOVING" and info["steps"] == 0 and info["seed"] == 3


#: check_env warnings that are expected: node features (robot-centred offsets, utility) have no
#: finite bound, and an env made without gymnasium.make has no spec to check render modes with.
EXPECTED_WARNINGS = ("A Box observation space minimum value is -infinity",
                     "A Box observation space maximum value is infinity",
                     "not having a spec")


def _unexpected(caught: list) -> list:
    return [str(w.message) for w in caught if not any(x in str(w.message) for x in EXPECTED_WARNINGS)]


def test_check_env_passes(server: Server) -> None:
    for kwargs in (dict(render_mode="rgb_array"), dict(render_mode="rgb_array", map_kind="tunnel")):
        e = Exploration(server.grpc, **kwargs)  # type: ignore[arg-type]
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            check_env(e, skip_render_check=False)
        e.close()
        assert not _unexpected(caught)


def test_random_valid_episode_ends(env: Exploration) -> None:
    rng = np.random.default_rng(0)
    obs, info = env.reset(seed=21, options={"max_steps": 40})
    total, steps = 0.0, 0
    terminated = truncated = False
    while not (terminated or truncated):
        action = int(rng.choice(np.flatnonzero(env.action_masks())))
        obs, reward, terminated, truncated, info = env.step(action)
        assert env.observation_space.contains(obs)
        assert info["invalid_action"] is False
        total += reward
        steps += 1
        assert steps <= 40
    assert info["status"] in ("STEP_LIMIT", "EXPLORATION_COMPLETE", "NO_REACHABLE_FRONTIER")
    assert truncated == (info["status"] == "STEP_LIMIT")
    assert info["travel_m"] > 0 and info["explored_rate"] > 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)


def test_small_uploaded_map_terminates(env: Exploration) -> None:
    # A corridor longer than the LiDAR range, so that exploring it takes a few moves.
    truth = np.full((20, 160), 100, np.int8)
    truth[2:-2, 2:-2] = 0
    rng = np.random.default_rng(1)
    obs, info = env.reset(seed=0, options={"map": cc.Grid(truth, 0.4), "start": (6, 10)})
    assert info["robot"] == (6, 10) and info["status"] == "MOVING"
    terminated = truncated = False
    reward = 0.0
    for _ in range(200):
        obs, reward, terminated, truncated, info = env.step(int(rng.choice(np.flatnonzero(env.action_masks()))))
        if terminated or truncated:
            break
    assert terminated and not truncated and info["status"] == "EXPLORATION_COMPLETE"
    assert reward > 10  # the completion bonus


def test_invalid_actions(server: Server) -> None:
    e = Exploration(server.grpc, invalid_penalty=-2.5)
    try:
        obs, _ = e.reset(seed=3)
        bad = int(np.flatnonzero(~e.action_masks())[0])
        obs2, r, term, trunc, info = e.step(bad)
        assert r == -2.5 and not term and not trunc and info["invalid_action"] is True
        assert all(np.array_equal(obs[k], obs2[k]) for k in obs)
        assert info["steps"] == 0  # nothing reached the server
    finally:
        e.close()
    e = Exploration(server.grpc, invalid_action="raise")
    try:
        e.reset(seed=3)
        bad = int(np.flatnonzero(~e.action_masks())[0])
        with pytest.raises(InvalidAction, match=f"slot {bad} is not a valid action"):
            e.step(bad)
    finally:
        e.close()


def test_invalid_actions_still_truncate(server: Server) -> None:
    e = Exploration(server.grpc)
    try:
        e.reset(seed=3, options={"max_steps": 3})
        bad = int(np.flatnonzero(~e.action_masks())[0])
        results = [e.step(bad) for _ in range(3)]
        assert [t for *_, t, _ in results] == [False, False, True]
    finally:
        e.close()


def test_seeds(env: Exploration) -> None:
    a, ia = env.reset(seed=1000)
    sa = env.session
    b, ib = env.reset(seed=1000)
    c, ic = env.reset(seed=1001)
    assert all(np.array_equal(a[k], b[k]) for k in a) and ia["robot"] == ib["robot"]
    assert sa != env.session  # a new server episode each time
    assert ia["robot"] != ic["robot"] or not all(np.array_equal(a[k], c[k]) for k in a)
    _, i1 = env.reset()
    assert 0 <= i1["seed"] < 1_000_000


def test_render(env: Exploration) -> None:
    env.reset(seed=3)
    env.step(int(np.flatnonzero(env.action_masks())[0]))
    img = env.render()
    assert img is not None and img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3
    h, w = env.map_size[1] * 2, env.map_size[0] * 2
    assert img.shape[:2] == (h, w)
    red = (img[:, :, 0] == 220) & (img[:, :, 1] == 0) & (img[:, :, 2] == 0)
    assert red.any()  # the robot
    ys, xs = np.nonzero(red)
    rx, ry = env.state.robot  # type: ignore[union-attr]
    assert abs(xs.mean() / 2 - rx) < 2 and abs(ys.mean() / 2 - ry) < 2


def test_env_over_http(server: Server) -> None:
    e = Exploration(server.http)
    try:
        assert isinstance(e.client, cc.HttpClient)
        obs, _ = e.reset(seed=3)
        obs2, *_ = e.step(int(np.flatnonzero(e.action_masks())[0]))
        assert e.observation_space.contains(obs2)
    finally:
        e.close()


def test_close_frees_the_session(server: Server) -> None:
    with cc.Client(server.grpc) as c:
        e = Exploration(c)
        e.reset(seed=3)
        sid = e.session
        e.close()
        with pytest.raises(cc.NotFound):
            c.simulator.observe(sid)  # type: ignore[arg-type]
        c.info()  # a client passed in stays open


def test_navigation_episode_and_goal_action(server: Server) -> None:
    e = Navigation(server.grpc, render_mode="rgb_array")
    try:
        obs, info = e.reset(seed=3)
        assert e.observation_space.contains(obs) and e.feature_dim == 9
        assert info["goal"] is not None and info["goal"] == e.goal
        goal_rows = np.flatnonzero(np.all(e.last_observation.require_policy().cells == e.goal, axis=1))  # type: ignore[union-attr]
        assert len(goal_rows) == 1, "the goal is one node"
        assert np.allclose(obs["node_inputs"][goal_rows[0], 6:], 0.0)
        real = obs["node_padding_mask"] == 0
        assert np.allclose(np.hypot(obs["node_inputs"][real, 6], obs["node_inputs"][real, 7])[
            np.arange(real.sum()) != goal_rows[0]], 1.0, atol=1e-5)
        # Random valid actions: the episode ends (step limit at the latest), every step is valid.
        rng = np.random.default_rng(0)
        obs, info = e.reset(seed=3, options={"max_steps": 40})
        terminated = truncated = False
        while not (terminated or truncated):
            slot = int(rng.choice(np.flatnonzero(e.action_masks())))
            obs, r, terminated, truncated, info = e.step(slot)
            assert not info["invalid_action"] and np.isfinite(r)
        assert info["status"] in ("GOAL_REACHED", "STEP_LIMIT")
        img = e.render()
        assert img is not None and img.shape[2] == 3
        assert (img == (0, 170, 0)).all(axis=2).any(), "the goal is drawn"
        # A goal one move away is an action slot at once; taking it ends the episode.
        obs, info = e.reset(seed=3)
        start = info["robot"]
        near = e.last_observation.require_policy().cells[obs["current_edge"][int(np.flatnonzero(e.action_masks())[0])]]  # type: ignore[union-attr]
        goal = (int(near[0]), int(near[1]))
        obs, info = e.reset(seed=3, options={"start": start, "goal": goal})
        assert info["goal"] == goal and tuple(info["robot"]) == tuple(start)
        cells = e.last_observation.require_policy().cells  # type: ignore[union-attr]
        slots = [k for k in np.flatnonzero(e.action_masks()) if tuple(cells[obs["current_edge"][k]]) == goal]
        assert len(slots) == 1, "the goal is an action"
        assert obs["node_inputs"][obs["current_edge"][slots[0]], 5] == 1.0, "the guidepost points at it"
        obs, r, terminated, truncated, info = e.step(int(slots[0]))
        assert terminated and not truncated and info["status"] == "GOAL_REACHED" and r > 19.0
        with pytest.raises(InvalidAction):
            _raise_invalid(server)
    finally:
        e.close()


def _raise_invalid(server: Server) -> None:
    n = Navigation(server.grpc, invalid_action="raise")
    try:
        n.reset(seed=3)
        bad = int(np.flatnonzero(~n.action_masks())[0])
        n.step(bad)
    finally:
        n.close()


def test_navigation_check_env(server: Server) -> None:
    e = Navigation(server.grpc, render_mode="rgb_array")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(e, skip_render_check=False)
    e.close()
    assert not _unexpected(caught)


def test_gymnasium_make(server: Server) -> None:
    register()
    e = gym.make("cogniplan/Exploration-v0", client=server.grpc, map_kind="tunnel")
    try:
        obs, _ = e.reset(seed=1)
        obs, *_ = e.step(int(np.flatnonzero(e.unwrapped.action_masks())[0]))  # type: ignore[attr-defined]
        assert e.observation_space.contains(obs)
    finally:
        e.close()


def test_episode_over_at_reset(env: Exploration) -> None:
    truth = np.full((30, 30), 100, np.int8)
    truth[2:-2, 2:-2] = 0
    obs, info = env.reset(seed=0, options={"map": cc.Grid(truth, 0.4), "start": (15, 15)})
    assert info["status"] == "EXPLORATION_COMPLETE"
    obs2, r, term, trunc, info = env.step(0)
    assert term and not trunc and r == 0.0 and info["steps"] == 0
    with pytest.raises(RuntimeError, match="call reset"):
        env.step(0)
