"""Layout prediction, against a server that loads the generator model. Skipped (with the reason
the server gives on /readyz) when the model is not loaded, e.g. a binary built without
models/generator.onnx; set COGNIPLAN_MODELS to a folder with generator.onnx to use another."""

from __future__ import annotations

from typing import Any, Iterator

import numpy as np
import pytest

import cogniplan_client as cc
from cogniplan_client.envs import Exploration

from .conftest import Server, belief_of_episode, make_client


@pytest.fixture(params=["grpc", "aio", "http"])
def mclient(request: pytest.FixtureRequest, model_server: Server) -> Iterator[Any]:
    c = make_client(request.param, model_server)
    yield c
    c.close()


def test_model_is_reported_loaded(mclient: Any) -> None:
    (m,) = mclient.info().models
    assert m.name == "generator" and m.loaded and len(m.sha256) == 64


def test_predict(mclient: Any) -> None:
    grid, pose, _ = belief_of_episode(mclient, seed=7)
    r = mclient.predict(grid, pose, n_predictions=4, layouts=True)
    assert isinstance(r, cc.PredictResult)
    assert r.p_free.shape == grid.shape and r.p_free.dtype == np.float32
    assert float(r.p_free.min()) >= 0.0 and float(r.p_free.max()) <= 1.0
    assert r.z.shape == (4, 3)
    assert r.layouts is not None and r.layouts.shape == (4, *grid.shape) and r.layouts.dtype == np.int8
    assert set(np.unique(r.layouts)) <= {-1, 0, 100}
    # known cells keep their value
    assert np.all(r.p_free[grid.free_mask()] == 1.0) and np.all(r.p_free[grid.occupied_mask()] == 0.0)
    assert r.timings.predict_ms > 0
    only = mclient.predict(grid, pose)
    assert only.layouts is None and only.z.shape == (4, 3)  # 0 = 4 predictions


def test_plan_with_predictions(mclient: Any) -> None:
    grid, pose, _ = belief_of_episode(mclient, seed=7)
    r = mclient.plan(grid, pose, n_predictions=1, predictions=True, probability=True)
    assert r.layouts is not None and r.layouts.shape == (1, *grid.shape)
    assert r.p_free is not None and r.p_free.shape == grid.shape
    assert r.z is not None and r.z.shape == (1, 3)
    assert r.timings.predict_ms > 0


def test_predictions_as_pngs_decode_to_the_same_arrays(mclient: Any) -> None:
    """png=True: the server sends layouts and P(free) as PNGs; the client decodes them into the
    arrays png=False gives (layouts exactly, P(free) to within half a 1/255 step)."""
    grid, pose, _ = belief_of_episode(mclient, seed=7)
    a = mclient.plan(grid, pose, n_predictions=4, predictions=True, probability=True)
    b = mclient.plan(grid, pose, n_predictions=4, predictions=True, probability=True, png=True)
    assert a.layouts is not None and b.layouts is not None and b.layouts.dtype == np.int8
    assert np.array_equal(a.layouts, b.layouts)
    assert a.p_free is not None and b.p_free is not None and b.p_free.dtype == np.float32
    assert b.p_free.shape == a.p_free.shape
    assert float(np.abs(a.p_free - b.p_free).max()) <= 0.5 / 255 + 1e-6
    assert a.status == b.status and np.array_equal(a.path, b.path)
    p = mclient.predict(grid, pose, n_predictions=4, layouts=True)
    q = mclient.predict(grid, pose, n_predictions=4, layouts=True, png=True)
    assert q.layouts is not None and np.array_equal(p.layouts, q.layouts)
    assert float(np.abs(p.p_free - q.p_free).max()) <= 0.5 / 255 + 1e-6


def test_predict_resamples_other_cell_sizes(mclient: Any) -> None:
    # A 0.1 m grid: predicted on a 0.4 m copy, answered at 0.1 m with the known cells kept.
    data = np.full((80, 80), -1, np.int8)
    data[20:60, 20:60] = 0
    data[20:60, 20] = 100
    grid = cc.Grid(data, 0.1)
    r = mclient.predict(grid, (4.0, 4.0))
    assert r.p_free.shape == (80, 80)
    assert np.all(r.p_free[21:60, 21:60] == 1.0)
    assert np.all(r.p_free[20:60, 20] == 0.0)
    assert np.all((r.p_free >= 0) & (r.p_free <= 1))


def test_exploration_env_with_predictions(model_server: Server) -> None:
    # With predictions the graph also covers predicted free space: seed 3's first observation has
    # 651 nodes, one more than the default 650 rows.
    env = Exploration(model_server.grpc, n_predictions=1, max_nodes=1024)
    try:
        obs, _ = env.reset(seed=3)
        assert env.observation_space.contains(obs) and obs["node_inputs"].shape[0] == 1024
        obs, *_ = env.step(int(np.flatnonzero(env.action_masks())[0]))
        assert env.observation_space.contains(obs)
    finally:
        env.close()


def test_simulator_trust_region(mclient: Any) -> None:
    sim = mclient.simulator
    r = sim.reset("room", seed=3, task="navigate", n_predictions=1, max_nodes=2048)
    try:
        o = sim.observe(r.session, label="risk+astar-z1", trust_region=True)
        p = o.require_policy()
        assert o.trust_region is not None and o.trust_region.shape == (25,) and o.trust_region.dtype == bool
        # risk+astar's own step is the first step of its best route: always inside; invalid slots never.
        assert o.label_slot is not None and o.trust_region[o.label_slot]
        assert not o.trust_region[p.edge_padding_mask == 1].any()
        assert sim.observe(r.session).trust_region is None, "no region unless asked"
    finally:
        sim.close(r.session)
    e = sim.reset("room", seed=3, task="navigate", n_predictions=0)
    try:
        with pytest.raises(cc.InvalidArgument) as err:
            sim.observe(e.session, trust_region=True)
        assert err.value.field == "trust_region"
    finally:
        sim.close(e.session)


def test_stream_navigate_with_the_learned_planner(mclient: Any) -> None:
    # A walled room with a wall across it, all known: the learned planner (its predictions behind
    # the trust region) goes round the wall to the goal.
    cells = np.zeros((40, 40), np.int8)
    cells[0, :] = cells[-1, :] = cells[:, 0] = cells[:, -1] = 100
    cells[20, 0:30] = 100
    grid = cc.Grid(cells, 0.4)
    pose = np.array([3.0, 3.0])
    goal = (3.0, 13.0)
    with mclient.stream(task="navigate", planner="cogniplan", goal=goal, n_predictions=1) as s:
        for _ in range(40):
            r = s.step(grid, pose)
            if r.status == "GOAL_REACHED":
                break
            assert r.moving and r.planner == "cogniplan", r
            pose = r.waypoint
        assert r.status == "GOAL_REACHED"
    assert np.allclose(pose, goal, atol=0.4)
