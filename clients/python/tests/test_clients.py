"""Every client call against a real server, for each client (gRPC, asyncio gRPC, HTTP)."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import numpy as np
import pytest

import cogniplan_client as cc
from cogniplan_client import Grid, RawGrid

from .conftest import Server, belief_of_episode


def test_info(client: Any) -> None:
    i = client.info()
    assert isinstance(i, cc.Info)
    assert i.version
    assert {"nearest", "utility"} <= set(i.explore_planners)
    assert {"astar", "dstar"} <= set(i.navigate_planners)
    assert i.planners("navigate") == i.navigate_planners
    assert i.limits.max_predictions == 7 and i.limits.max_cells > 0
    assert [m.name for m in i.models] == ["generator"]
    assert i.models[0].loaded is False  # the fixture server runs with --no-models


def test_plan_explore(client: Any, belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    r = client.plan(grid, pose, planner="utility", graph=True)
    assert isinstance(r, cc.PlanResult)
    assert r.status == "MOVING" and r.moving and r.planner == "utility"
    assert r.waypoint is not None and r.waypoint.shape == (2,) and r.waypoint.dtype == np.float64
    assert r.waypoint_cell is not None
    assert grid.cell_of(*r.waypoint) == r.waypoint_cell
    assert r.path.ndim == 2 and r.path.shape[1] == 2 and len(r.path) >= 1
    assert np.allclose(r.path[-1], r.waypoint)
    assert r.timings.total_ms > 0 and r.timings.graph_ms >= 0
    assert r.layouts is None and r.p_free is None and r.z is None
    g = r.graph
    assert g is not None and g.n_nodes > 1
    assert g.positions.shape == (g.n_nodes, 2) and g.cells.shape == (g.n_nodes, 2)
    assert g.robot_node is not None and tuple(g.cells[g.robot_node]) == grid.cell_of(*pose)
    assert len(g.edges()) > 0 and all(0 <= i < g.n_nodes for e in g.edges() for i in e)
    assert r.session == ""


def test_plan_same_answer_on_every_transport(server: Server, belief: "tuple[Grid, tuple[float, float]]") -> None:
    from .conftest import make_client

    grid, pose = belief
    results = {}
    for kind in ("grpc", "aio", "http"):
        c = make_client(kind, server)
        try:
            results[kind] = c.plan(grid, pose, planner="nearest", graph=True)
        finally:
            c.close()
    a = results["grpc"]
    for k, b in results.items():
        assert b.status == a.status and b.waypoint_cell == a.waypoint_cell, k
        assert np.array_equal(b.path, a.path), k
        assert np.array_equal(b.graph.cells, a.graph.cells), k  # type: ignore[union-attr]


def test_plan_without_waypoint_says_why(client: Any) -> None:
    free = Grid(np.zeros((10, 10), np.int8), 0.4)
    r = client.plan(free, (2.0, 2.0))
    assert r.status == "EXPLORATION_COMPLETE" and not r.moving
    assert r.waypoint is None and r.waypoint_cell is None and r.path.shape == (0, 2)


def test_plan_navigate(client: Any) -> None:
    grid = Grid(np.zeros((30, 30), np.int8), 0.4)
    r = client.plan(grid, (1.0, 1.0), task="navigate", goal=(10.0, 10.0), planner="astar")
    assert r.status == "MOVING" and r.planner == "astar"
    assert r.waypoint is not None
    d0 = np.hypot(10.0 - 1.0, 10.0 - 1.0)
    assert np.hypot(*(np.array([10.0, 10.0]) - r.waypoint)) < d0
    at = client.plan(grid, (10.0, 10.0), task="navigate", goal=(10.1, 10.1))
    assert at.status == "GOAL_REACHED" and at.waypoint is None


def test_png_decoded_here_and_on_the_server_agree(client: Any, belief: "tuple[Grid, tuple[float, float]]",
                                                tmp_path: Path) -> None:
    grid, pose = belief
    p = tmp_path / "belief.png"
    grid.to_png(p)
    here = Grid.from_png(p, resolution=grid.resolution)
    assert here == grid
    raw = RawGrid.from_png_file(p, resolution=grid.resolution)
    a = client.plan(here, pose, graph=True)
    b = client.plan(raw, pose, graph=True)
    assert a.waypoint_cell == b.waypoint_cell
    assert np.array_equal(a.graph.cells, b.graph.cells)  # type: ignore[union-attr]


def test_predict_and_predictions_need_the_model(client: Any, belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    with pytest.raises(cc.Unavailable) as e:
        client.predict(grid, pose, n_predictions=4)
    assert not isinstance(e.value, cc.ServerUnreachable)
    assert "generator model" in e.value.message and "--no-models" in e.value.message
    with pytest.raises(cc.Unavailable, match="n_predictions > 0 needs the generator model"):
        client.plan(grid, pose, n_predictions=4)


# ---------------------------------------------------------------------------------- streams


def test_stream_follows_a_simulated_robot(client: Any) -> None:
    """The robot loop: the simulator plays the robot, the stream decides each move."""
    sim = client.simulator
    ep = sim.reset("room", seed=11)
    try:
        with client.stream(task="explore", planner="nearest") as s:
            sessions = set()
            for _ in range(6):
                o = sim.observe(ep.session, belief=True)
                grid = o.belief
                r = s.step(grid, grid.centre_of(*o.state.robot))
                sessions.add(r.session)
                if not r.moving:
                    break
                st = sim.step(ep.session, waypoint=r.waypoint_cell)
                assert st.robot == r.waypoint_cell and st.steps >= 1
            assert len(sessions) == 1 and s.session in sessions and s.session
        assert s.closed
        with pytest.raises(cc.CogniplanError, match="closed"):
            s.step(grid, grid.centre_of(*o.state.robot))
    finally:
        sim.close(ep.session)


def test_stream_errors(client: Any, belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    with client.stream(planner="utility") as s:
        s.step(grid, pose)
        small = Grid(np.zeros((5, 5), np.int8), grid.resolution)
        with pytest.raises(cc.InvalidArgument) as e:
            s.step(small, (1.0, 1.0))
        assert e.value.field == "grid" and "every message must keep it" in e.value.message
        if client.transport == "http":
            # An HTTP stream survives an error; the session goes on.
            assert s.step(grid, pose).session == s.session
        else:
            # The server ends a gRPC stream at its first error.
            assert s.closed
    with client.stream(planner="no-such-planner") as s:
        with pytest.raises(cc.InvalidArgument) as e:
            s.step(grid, pose)
        assert e.value.field == "planner"


def test_http_stream_close_deletes_the_session(http_client: cc.HttpClient,
                                               belief: "tuple[Grid, tuple[float, float]]") -> None:
    grid, pose = belief
    s = http_client.stream()
    sid = s.step(grid, pose).session
    s.close()
    with pytest.raises(cc.NotFound) as e:
        http_client._json("POST", f"/v1/streams/{sid}", {"grid": {"resolution": 0.4}, "pose": {"x": 0, "y": 0}})
    assert e.value.http_status == 404 and sid in e.value.message


def test_stream_navigate(client: Any) -> None:
    grid = Grid(np.zeros((40, 40), np.int8), 0.4)
    pose = np.array([1.0, 1.0])
    with client.stream(task="navigate", planner="dstar", goal=(14.0, 14.0)) as s:
        for _ in range(20):
            r = s.step(grid, pose)
            if r.status == "GOAL_REACHED":
                break
            assert r.moving
            pose = r.waypoint
        assert r.status == "GOAL_REACHED"


# -------------------------------------------------------------------------------- simulator


def test_simulator_reset_observe_step_close(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("tunnel", seed=5, max_steps=50)
    assert isinstance(r, cc.ResetResult) and r.session and r.width > 0 and r.height > 0
    assert r.state.status == "MOVING" and r.state.steps == 0 and r.state.max_steps == 50 and r.state.reward == 0
    o = sim.observe(r.session, belief=True, critic=True)
    p = o.policy
    assert p.node_inputs.shape == (p.max_nodes, p.feature_dim) and p.node_inputs.dtype == np.float32
    assert p.edge_mask.shape == (p.max_nodes, p.max_nodes)
    assert p.node_padding_mask.shape == (p.max_nodes,) and int((p.node_padding_mask == 0).sum()) == p.n_nodes
    assert p.current_edge.shape == (25,) and p.edge_padding_mask.shape == (25,)
    assert p.cells.shape == (p.n_nodes, 2) and tuple(p.cells[p.current_index]) == o.state.robot
    assert o.critic is not None and o.critic.max_nodes == p.max_nodes
    assert o.belief is not None and o.belief.shape == (r.height, r.width)
    slot = int(p.valid_slots()[0])
    target = tuple(p.cells[p.current_edge[slot]])
    st = sim.step(r.session, slot=slot)
    assert st.steps == 1 and st.robot == target and st.travel_m > 0
    st = sim.step(r.session, planner="utility")
    assert st.steps == 2
    assert sim.close(r.session) is True
    assert sim.close(r.session) is False
    with pytest.raises(cc.NotFound):
        sim.step(r.session, planner="utility")


def test_simulator_runs_an_episode_to_its_end(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("tunnel", seed=2)
    st = r.state
    while not st.done:
        st = sim.step(r.session, planner="nearest")
    assert st.status == "EXPLORATION_COMPLETE" and st.terminated and not st.truncated
    assert st.explored_rate > 0.9 and st.reward > 10  # the +20 completion bonus
    with pytest.raises(cc.InvalidArgument, match="the episode has ended"):
        sim.step(r.session, planner="nearest")
    sim.close(r.session)
    r = sim.reset("room", seed=2, max_steps=3)
    for _ in range(3):
        st = sim.step(r.session, planner="utility")
    assert st.done and st.status == "STEP_LIMIT" and st.truncated and not st.terminated
    sim.close(r.session)


def test_simulator_uploaded_map_and_start(client: Any) -> None:
    truth = np.full((40, 60), 100, np.int8)
    truth[2:-2, 2:-2] = 0
    r = client.simulator.reset(map=Grid(truth, 0.4), start=(10, 10), task="explore")
    assert (r.width, r.height) == (60, 40) and r.state.robot == (10, 10)
    client.simulator.close(r.session)
    with pytest.raises(cc.InvalidArgument) as e:
        client.simulator.reset(map=Grid(truth, 0.4), map_kind="room")
    assert e.value.field == "map_kind"


def test_simulator_navigation(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("room", seed=3, task="navigate")
    assert r.goal is not None and r.start != r.goal
    o = sim.observe(r.session, belief=True, critic=True, label="oracle")
    p = o.require_policy()
    assert o.label_slot is not None and p.edge_padding_mask[o.label_slot] == 0
    assert p.feature_dim == 9 and o.critic is not None and o.critic.feature_dim == 9
    assert any(tuple(c) == r.goal for c in p.cells[: p.n_nodes]), "the goal is a node"
    assert o.belief is not None and o.belief.data.shape == (r.height, r.width)
    st = r.state
    while not st.done:
        st = sim.step(r.session, planner="astar")
    assert st.status == "GOAL_REACHED"
    assert sim.observe(r.session, label="oracle").label_slot is None, "no label after the end"
    sim.close(r.session)


def test_simulator_slot_costs(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("room", seed=3, task="navigate")
    try:
        o = sim.observe(r.session, label="oracle", costs=True)
        p = o.require_policy()
        assert o.slot_costs is not None and o.slot_costs.shape == (25,)
        valid = p.edge_padding_mask == 0
        assert (o.slot_costs[~valid] == -1).all() and (o.slot_costs[valid] > 0).all()
        # The oracle steps along a true shortest route: its slot is (one of) the cheapest.
        assert o.label_slot is not None
        assert o.slot_costs[o.label_slot] <= o.slot_costs[valid].min() + 1e-3
        # No costs unless asked.
        assert sim.observe(r.session).slot_costs is None
    finally:
        sim.close(r.session)
    e = sim.reset("room", seed=3, task="explore")
    try:
        with pytest.raises(cc.InvalidArgument) as err:
            sim.observe(e.session, costs=True)
        assert err.value.field == "costs"
    finally:
        sim.close(e.session)


def test_simulator_rollout_costs(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("room", seed=3, task="navigate")
    try:
        o = sim.observe(r.session, label="astar", costs=True)
        p = o.require_policy()
        valid = np.flatnonzero(p.edge_padding_mask == 0)
        q = sim.observe(r.session, rollout="astar", rollout_slots=valid[:2]).rollout_costs
        assert q is not None and q.shape == (25,) and q.dtype == np.float32
        # Only the slots asked for are rolled out, and none beats the true shortest cost-to-go.
        assert (q[valid[:2]] >= o.slot_costs[valid[:2]] - 1e-3).all()
        assert (np.delete(q, valid[:2]) == -1).all()
        # A* itself: its slot's rollout is the travel of its own episode; the session stays put.
        assert o.label_slot is not None
        q_astar = sim.observe(r.session, rollout="astar", rollout_slots=[o.label_slot]).rollout_costs
        # Cut short after one step, the true distance left is added: still no cheaper than the truth.
        q_cut = sim.observe(r.session, rollout="astar", rollout_slots=[o.label_slot], rollout_steps=1).rollout_costs
        assert q_cut is not None and q_cut[o.label_slot] >= o.slot_costs[o.label_slot] - 1e-3
        st = sim.step(r.session, planner="astar")
        assert st.steps == 1, "the rollouts did not move the session"
        while not st.done:
            st = sim.step(r.session, planner="astar")
        assert st.status == "GOAL_REACHED"
        assert q_astar is not None and abs(float(q_astar[o.label_slot]) - st.travel_m) < 1e-3
    finally:
        sim.close(r.session)
    e = sim.reset("room", seed=3, task="explore")
    try:
        with pytest.raises(cc.InvalidArgument) as err:
            sim.observe(e.session, rollout="astar")
        assert err.value.field == "rollout"
    finally:
        sim.close(e.session)


def test_simulator_bad_actions(client: Any) -> None:
    sim = client.simulator
    r = sim.reset("room", seed=3)
    try:
        o = sim.observe(r.session)
        bad = int(np.flatnonzero(o.policy.edge_padding_mask == 1)[0])
        with pytest.raises(cc.InvalidArgument) as e:
            sim.step(r.session, slot=bad)
        assert e.value.field == "slot" and f"slot {bad} is not a valid action" in e.value.message
        with pytest.raises(cc.InvalidArgument) as e:
            sim.step(r.session, waypoint=(1, 1))
        assert e.value.field == "waypoint"
        with pytest.raises(cc.InvalidArgument) as e:
            sim.step(r.session, planner="astar")
        assert e.value.field == "planner"
        with pytest.raises(ValueError, match="exactly one"):
            sim.step(r.session, slot=1, planner="nearest")
        assert sim.observe(r.session).state.steps == 0
    finally:
        sim.close(r.session)


# ---------------------------------------------------------------------- asyncio, natively


def test_async_client_concurrent_calls(server: Server) -> None:
    async def main() -> None:
        async with cc.AsyncClient(server.grpc) as c:
            await c.wait_ready()
            grid, pose, _ = await _belief(c)
            rs = await asyncio.gather(*(c.plan(grid, pose, planner=p) for p in ("nearest", "utility", "nearest")))
            assert [r.planner for r in rs] == ["nearest", "utility", "nearest"]
            assert rs[0].waypoint_cell == rs[2].waypoint_cell
            async with c.stream(planner="utility") as s:
                a = await s.step(grid, pose)
                b = await s.step(grid, pose)
                assert a.session == b.session != ""

    async def _belief(c: cc.AsyncClient) -> Any:
        r = await c.simulator.reset("room", seed=4)
        o = await c.simulator.observe(r.session, belief=True)
        await c.simulator.close(r.session)
        return o.belief, o.belief.centre_of(*o.state.robot), r.session

    asyncio.run(main())


def test_http_service_routes(http_client: cc.HttpClient) -> None:
    assert http_client.healthz() is True
    ready, text = http_client.readyz()
    assert ready is False and "--no-models" in text
    assert "cogniplan_" in http_client.metrics()
    doc = http_client.openapi()
    assert "/v1/plan" in doc["paths"] and "/v1/simulator/step" in doc["paths"]


def test_belief_helper_is_partial(grpc_client: cc.Client) -> None:
    grid, pose, _ = belief_of_episode(grpc_client, seed=9, kind="outdoor")
    assert grid.unknown_mask().any() and grid.free_mask().any()
    assert grid.free_mask()[grid.cell_of(*pose)[::-1]]


def test_observation_fits_max_nodes_for_a_whole_outdoor_episode(grpc_client: cc.Client) -> None:
    sim = grpc_client.simulator
    # This map outgrows the paper's 650 nodes late in the episode (655 at step ~203): the
    # default session says so clearly, and a session with more rows observes it to the end.
    r = sim.reset("outdoor", seed=3, max_nodes=1024)
    assert r.max_nodes == 1024
    try:
        st = r.state
        biggest = 0
        while not st.done:
            st = sim.step(r.session, planner="nearest")
            o = sim.observe(r.session).require_policy()
            assert o.n_nodes <= o.max_nodes == 1024
            biggest = max(biggest, o.n_nodes)
        assert biggest > 650
    finally:
        sim.close(r.session)



def test_thresholds_and_origin_reach_the_server(client: Any) -> None:
    data = np.full((10, 10), 30, np.int8)  # 30 is unknown with the default thresholds 19 / 65
    g = Grid(data, 0.5, origin=(-3.0, 4.0))
    with pytest.raises(cc.InvalidArgument, match="unknown cell"):
        client.plan(g, (-0.75, 6.25))
    g = Grid(data, 0.5, origin=(-3.0, 4.0), free_threshold=40, occupied_threshold=80)
    r = client.plan(g, (-0.75, 6.25), graph=True)
    assert r.status == "EXPLORATION_COMPLETE"
    assert r.graph is not None and tuple(r.graph.cells[r.graph.robot_node]) == (4, 4)
    assert np.allclose(r.graph.positions[r.graph.robot_node], g.centre_of(4, 4))
    with pytest.raises(cc.InvalidArgument) as e:
        client.plan(Grid(data, 0.5, free_threshold=90, occupied_threshold=80), (1.0, 1.0))
    assert e.value.field == "grid.free_threshold"
