"""End-to-end checks through a real ROS master (started by clients/ros/run-tests.sh).

Each test launches explore.launch (sim robot + bridge) with roslaunch against the running master
and the running cogniplan server ($COGNIPLAN_HTTP), then follows /sim/state, /cogniplan/status and
/way_point until the episode ends. One rospy node per pytest process (spec pitfall 3).
"""
import contextlib
import json
import os
import signal
import subprocess
import threading
import time
import uuid

import pytest
import rospy
from geometry_msgs.msg import PointStamped
from std_msgs.msg import Float32, String

SERVER = os.environ.get("COGNIPLAN_HTTP", "http://127.0.0.1:8080")
LOG_DIR = os.environ.get("COGNIPLAN_ROS_LOGS", "/tmp")


class Watcher:
    def __init__(self):
        self.lock = threading.Lock()
        self.states = []
        self.statuses = []
        self.waypoints = 0
        self.wp_stamp = None
        self.wp_last = None
        self.runtimes = []
        rospy.Subscriber("/sim/state", String, self.on_state, queue_size=100)
        rospy.Subscriber("/cogniplan/status", String, self.on_status, queue_size=100)
        rospy.Subscriber("/way_point", PointStamped, self.on_wp, queue_size=100)
        rospy.Subscriber("/runtime", Float32, self.on_rt, queue_size=100)

    def on_state(self, m):
        with self.lock:
            self.states.append(json.loads(m.data))

    def on_status(self, m):
        with self.lock:
            self.statuses.append(m.data)

    def on_wp(self, m):
        with self.lock:
            self.waypoints += 1
            self.wp_stamp = m.header.stamp
            self.wp_last = (m.point.x, m.point.y)

    def on_rt(self, m):
        with self.lock:
            self.runtimes.append(m.data)

    def reset(self):
        with self.lock:
            self.states, self.statuses, self.waypoints, self.runtimes = [], [], 0, []
            self.wp_stamp = None

    def last_state(self, run_id):
        with self.lock:
            for s in reversed(self.states):
                if s.get("run_id") == run_id:
                    return s
        return None


@pytest.fixture(scope="session")
def watcher():
    rospy.init_node("cogniplan_e2e_checker", anonymous=True, disable_signals=True)
    return Watcher()


def run_episode(watcher, timeout, run_id=None, **args):
    run_id = run_id or uuid.uuid4().hex[:8]
    watcher.reset()
    argv = ["roslaunch", "cogniplan_ros", "explore.launch", "server:=" + SERVER, "run_id:=" + run_id]
    argv += ["%s:=%s" % kv for kv in args.items()]
    log = open(os.path.join(LOG_DIR, "launch-%s-%s.log" % (args.get("task", "explore"), run_id)), "w")
    t0 = time.monotonic()
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        st = None
        while time.monotonic() - t0 < timeout:
            assert proc.poll() is None, "roslaunch exited early (rc %s), see %s" % (proc.returncode, log.name)
            st = watcher.last_state(run_id)
            if st is not None and st.get("done"):
                break
            time.sleep(0.2)
        elapsed = time.monotonic() - t0
        time.sleep(0.5)  # let the bridge publish its final status
        with watcher.lock:
            statuses = list(watcher.statuses)
            wps = watcher.waypoints
            rts = list(watcher.runtimes)
            others = sorted({str(s.get("run_id")) for s in watcher.states} - {run_id})
        summary = dict(state=st, run_id=run_id, other_run_ids=others, elapsed_s=round(elapsed, 1),
                       waypoints_received=wps,
                       plans=len(rts), median_runtime_ms=sorted(rts)[len(rts) // 2] if rts else None,
                       last_statuses=statuses[-3:], errors=[s for s in statuses if s.startswith("ERROR")][:5])
        print("\nEPISODE", json.dumps(summary))
        return st, statuses, summary
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)  # SIGTERM, not SIGINT (spec pitfall 6)
            proc.wait(15)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        log.close()


def test_full_exploration(watcher):
    st, statuses, summary = run_episode(watcher, float(os.environ.get("EXPLORE_TIMEOUT", 150)),
                                        task="explore", planner="utility", map_kind="room", seed=1)
    assert st is not None, "no /sim/state from the sim robot: %s" % summary
    assert st["done"], "episode not finished in time: %s" % summary
    assert st["status"] == "EXPLORATION_COMPLETE", summary
    assert st["explored_rate"] > 0.99, summary
    assert st["rejected_waypoints"] == 0, "the simulator rejected bridge waypoints: %s" % summary
    # The bridge planned every step over ROS: one MOVING plan per simulator step (90% of them seen, allowing for dropped messages). (The
    # server's stateless completion rule, "no frontier utility left", can lag the simulator's
    # "explored rate > 0.9999", so the bridge's last status may still be MOVING.)
    assert statuses.count("MOVING") >= 0.9 * st["steps"], summary
    assert not [s for s in statuses if s.startswith("ERROR")], summary


def test_navigation_to_goal(watcher):
    # A run_id of digits with a leading zero: the launch file must pass it on as a string
    # (roslaunch reads an untyped 01234567 as the integer 1234567).
    st, statuses, summary = run_episode(watcher, float(os.environ.get("NAV_TIMEOUT", 60)),
                                        task="navigate", planner="astar", map_kind="tunnel", seed=1,
                                        run_id="0%07d" % (uuid.uuid4().int % 10**7))
    assert st is not None and st["done"], summary
    assert st["status"] == "GOAL_REACHED", summary
    assert st["rejected_waypoints"] == 0, summary


def test_predictions_reach_ros(watcher):
    """With n_predictions > 0 the bridge publishes P(free) (x100) and a predicted layout as
    OccupancyGrids of the map's size; known cells keep their value."""
    from nav_msgs.msg import OccupancyGrid
    got = {"unc": [], "pred": [], "map": []}
    lock = threading.Lock()

    def keep(name):
        def cb(m):
            with lock:
                got[name].append(m)
        return cb

    subs = [rospy.Subscriber("/cogniplan/uncertainty", OccupancyGrid, keep("unc"), queue_size=10),
            rospy.Subscriber("/cogniplan/predicted_map", OccupancyGrid, keep("pred"), queue_size=10),
            rospy.Subscriber("/map", OccupancyGrid, keep("map"), queue_size=10)]
    try:
        st, statuses, summary = run_episode(watcher, 60, task="explore", planner="nearest",
                                            map_kind="room", seed=2, n_predictions=1, max_steps=4)
        assert st is not None and st["done"], summary
        with lock:
            unc, pred, maps = list(got["unc"]), list(got["pred"]), list(got["map"])
        assert unc and pred and maps, "uncertainty %d, predicted %d, map %d messages" % (len(unc), len(pred), len(maps))
        u, m = unc[-1], maps[-1]
        assert (u.info.width, u.info.height) == (m.info.width, m.info.height)
        vals = set(u.data)
        assert vals <= set(range(0, 101)), sorted(vals)[:10]
        p = pred[-1]
        assert len(p.data) == len(m.data)
        # The first map that was planned on is not known here exactly; but every cell known free
        # or occupied in the earliest map stays so in the predicted layout.
        first = maps[0]
        if len(first.data) == len(p.data):
            for a, b in zip(first.data, p.data):
                if a in (0, 100):
                    assert a == b
    finally:
        for sub in subs:
            sub.unregister()


@contextlib.contextmanager
def bridge_alone(watcher, server, log_name, *launch_args):
    """The bridge without the simulator (sim:=false) against `server` (more roslaunch arguments
    in `launch_args`), and publishers of its map and odometry; stopped and unregistered
    afterwards."""
    from nav_msgs.msg import OccupancyGrid, Odometry
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    odom_pub = rospy.Publisher("/state_estimation", Odometry, queue_size=1, latch=True)
    watcher.reset()
    argv = ["roslaunch", "cogniplan_ros", "explore.launch", "server:=" + server, "sim:=false", *launch_args]
    log = open(os.path.join(LOG_DIR, log_name), "w")
    proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        yield proc, map_pub, odom_pub
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(15)
        except ProcessLookupError:
            pass
        log.close()
        map_pub.unregister()
        odom_pub.unregister()


def _grid(n, free_cols):
    """An n x n map at 0.4 m: walls round the border, columns < free_cols free, the rest unknown."""
    from nav_msgs.msg import OccupancyGrid
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.header.stamp = rospy.Time.now()
    m.info.width = m.info.height = n
    m.info.resolution = 0.4
    m.info.origin.orientation.w = 1.0
    m.data = [100 if x in (0, n - 1) or y in (0, n - 1) else (0 if x < free_cols else -1)
              for y in range(n) for x in range(n)]
    return m


def _odom(x, y):
    from nav_msgs.msg import Odometry
    o = Odometry()
    o.header.frame_id = "map"
    o.header.stamp = rospy.Time.now()
    o.pose.pose.position.x, o.pose.pose.position.y = x, y
    o.pose.pose.orientation.w = 1.0
    return o


def _errors_until(watcher, prefix, count, publish, timeout=20.0):
    """Publishes (`publish()`) every 0.3 s until `count` statuses start with `prefix`."""
    t0 = time.monotonic()
    errors = []
    while time.monotonic() - t0 < timeout and len(errors) < count:
        publish()
        with watcher.lock:
            errors = [x for x in watcher.statuses if x.startswith(prefix)]
        time.sleep(0.3)
    print("\nSTATUSES", errors[:count])
    return errors


def _backs_off(watcher, server, log_name, prefix):
    """Runs the bridge alone against `server` with a map and a pose until three statuses start
    with `prefix`; checks that they came with growing retry delays and the bridge kept running."""
    with bridge_alone(watcher, server, log_name) as (proc, map_pub, odom_pub):
        m = _grid(20, 10)

        def publish():
            map_pub.publish(m)
            odom_pub.publish(_odom(2.0, 2.0))
        errors = _errors_until(watcher, prefix, 3, publish)
        assert len(errors) >= 3, errors
        assert "retry 1 in 0.25 s" in errors[0] and "retry 2 in 0.50 s" in errors[1], errors
        assert proc.poll() is None
        return errors


def test_server_down_backoff(watcher):
    """Bridge alone (sim:=false) against a port nobody listens on: it must say so on
    /cogniplan/status with growing retry delays and keep running."""
    import socket
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    dead = "http://127.0.0.1:%d" % s.getsockname()[1]
    s.close()
    _backs_off(watcher, dead, "launch-down.log", "ERROR server unreachable")


def test_bridge_follows_input_changes(watcher):
    """Bridge alone (sim:=false) against the real server: a map that grows gets a new stream;
    a NaN pose is invalid input (no back-off, not "unreachable") and, like a rejected pose, stops
    the old waypoint from being republished; good input plans again."""
    def wait_status(pred, timeout=10.0, since=0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            with watcher.lock:
                hit = [s for s in watcher.statuses[since:] if pred(s)]
            if hit:
                return hit[0]
            time.sleep(0.1)
        with watcher.lock:
            raise AssertionError("no such status; got %s" % watcher.statuses[since:][-5:])

    def marks():
        with watcher.lock:
            return len(watcher.statuses), watcher.waypoints

    with bridge_alone(watcher, SERVER, "launch-inputs.log") as (proc, map_pub, odom_pub):
        def odom(x, y):
            odom_pub.publish(_odom(x, y))
        time.sleep(1.0)
        # A map stamped an hour ago (a static map_server map): the waypoint has the pose's stamp.
        old_map = _grid(20, 10)
        old_map.header.stamp = rospy.Time.now() - rospy.Duration(3600)
        map_pub.publish(old_map)
        odom(2.0, 2.0)
        wait_status(lambda s: s == "MOVING", timeout=20)
        time.sleep(0.3)
        with watcher.lock:
            age = (rospy.Time.now() - watcher.wp_stamp).to_sec()
        assert 0 <= age < 60, "waypoint stamped %.0f s ago" % age
        # The map grows (a SLAM map): the bridge opens a new stream instead of being refused.
        n, _ = marks()
        map_pub.publish(_grid(30, 15))
        odom(2.1, 2.0)
        got = wait_status(lambda s: s == "MOVING" or s.startswith("ERROR"), since=n)
        assert got == "MOVING", got
        # A NaN pose: invalid input at once, nothing sent, no waypoint republished.
        n, _ = marks()
        odom(float("nan"), 2.0)
        got = wait_status(lambda s: s.startswith("ERROR"), since=n)
        assert got.startswith("ERROR invalid input: the pose is not finite"), got
        time.sleep(0.3)  # a waypoint sent just before the status may still be on its way
        _, w0 = marks()
        time.sleep(1.5)
        n2, w1 = marks()
        assert w1 == w0, "%d waypoints republished after invalid input" % (w1 - w0)
        with watcher.lock:
            assert not [s for s in watcher.statuses[n:] if "unreachable" in s or "retry" in s], watcher.statuses[n:]
        # Good input plans again; then a pose in the wall is rejected and stops the waypoint too.
        odom(2.0, 2.2)
        wait_status(lambda s: s == "MOVING", since=n2)
        n, _ = marks()
        odom(0.2, 2.0)
        got = wait_status(lambda s: s.startswith("ERROR"), since=n)
        assert got.startswith("ERROR request rejected"), got
        time.sleep(0.3)
        _, w0 = marks()
        time.sleep(1.5)
        _, w1 = marks()
        assert w1 == w0, "%d waypoints republished after a rejection" % (w1 - w0)
        # A cell that is not -1 or 0..100 is invalid input, named by its cell (the bridge
        # classifies the cells itself and sends a PNG).
        n, _ = marks()
        bad = _grid(30, 15)
        bad.data[3 * 30 + 7] = 101
        map_pub.publish(bad)
        odom(2.0, 2.0)
        got = wait_status(lambda s: s.startswith("ERROR"), since=n)
        assert got == "ERROR invalid input: the map's cell (7, 3) holds 101, not -1 (unknown) or 0..100", got
        # A map whose origin is rotated (the server has no rotated maps) is invalid input.
        n, _ = marks()
        rotated = _grid(30, 15)
        rotated.info.origin.orientation.z, rotated.info.origin.orientation.w = 0.7071068, 0.7071068
        map_pub.publish(rotated)
        odom(2.0, 2.0)
        got = wait_status(lambda s: s.startswith("ERROR"), since=n)
        assert got.startswith("ERROR invalid input: the map's origin is rotated"), got
        assert proc.poll() is None


def test_bad_parameters_stop_the_bridge_with_a_message():
    script = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "scripts", "bridge_node.py")
    for param, text in (("_rate:=0", "~rate must be"), ("_task:=explor", "~task must be"),
                        ("_pose_source:=odometry", "~pose_source must be"),
                        ("_free_threshold:=70", "~free_threshold (70) must be below ~occupied_threshold (0 = 65)"),
                        ("_goal_tolerance:=-1", "~goal_tolerance must be metres >= 0"),
                        ("_robot_radius:=-0.3", "~robot_radius must be metres >= 0")):
        r = subprocess.run([script, param, "__name:=cogniplan_bridge_bad_" + uuid.uuid4().hex[:6]],
                           stdout=subprocess.PIPE, stderr=subprocess.STDOUT, timeout=60)
        out = r.stdout.decode("utf-8", "replace")
        assert r.returncode == 2, (param, r.returncode, out[-500:])
        assert text in out and "Traceback" not in out, out[-500:]


def test_a_wrong_server_path_backs_off_and_says_so(watcher):
    """~server with a path after the host: every POST /v1/streams is a 404. The bridge backs off
    and names the URL (it reopened ten times a second, saying "stream lost")."""
    errors = _backs_off(watcher, SERVER + "/v1", "launch-404.log", "ERROR")
    assert all("no cogniplan stream API at %s/v1" % SERVER in e for e in errors[:3]), errors


def test_a_cancelled_goal_stops_the_robot(watcher):
    """Navigation, bridge alone: a message on /cogniplan/cancel drops the goal. No waypoint is
    republished after the robot's own pose is sent as its last one, the path is cleared, the status
    says so; a new goal plans again, from a pose off
    the stream's lattice (the server answered ROBOT_IN_OBSTACLE there), and a pose within
    ~goal_tolerance (0.25 m) of it is GOAL_REACHED."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    from std_msgs.msg import Empty
    paths = []
    path_sub = rospy.Subscriber("/cogniplan/path", Path, lambda m: paths.append(len(m.poses)), queue_size=10)
    goal_pub = rospy.Publisher("/goal", PoseStamped, queue_size=1, latch=True)
    cancel_pub = rospy.Publisher("/cogniplan/cancel", Empty, queue_size=1)

    def goal(x, y):
        g = PoseStamped()
        g.header.frame_id = "map"
        g.header.stamp = rospy.Time.now()
        g.pose.position.x, g.pose.position.y = x, y
        g.pose.orientation.w = 1.0
        goal_pub.publish(g)

    def wait_status(want, since, timeout=20.0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < timeout:
            with watcher.lock:
                if want in watcher.statuses[since:]:
                    return
            time.sleep(0.1)
        with watcher.lock:
            raise AssertionError("no %r; got %s" % (want, watcher.statuses[since:][-5:]))

    try:
        with bridge_alone(watcher, SERVER, "launch-cancel.log", "task:=navigate", "planner:=astar") as (
                proc, map_pub, odom_pub):
            time.sleep(1.0)
            map_pub.publish(_grid(20, 10))
            odom_pub.publish(_odom(2.0, 2.0))
            goal(6.0, 6.0)
            wait_status("MOVING", 0)
            n = len(watcher.statuses)
            # Cancel until the bridge has it (the subscription may still be connecting).
            t0 = time.monotonic()
            while time.monotonic() - t0 < 10:
                cancel_pub.publish(Empty())
                with watcher.lock:
                    if "WAITING for goal (the last one was cancelled)" in watcher.statuses[n:]:
                        break
                time.sleep(0.3)
            wait_status("WAITING for goal (the last one was cancelled)", n, timeout=1)
            time.sleep(0.3)
            with watcher.lock:
                w0, last = watcher.waypoints, watcher.wp_last
            # The last waypoint is where the robot is: a waypoint follower stops there.
            assert last == (2.0, 2.0), last
            odom_pub.publish(_odom(2.1, 2.0))  # the robot still reports poses
            time.sleep(1.5)
            with watcher.lock:
                w1 = watcher.waypoints
            assert w1 == w0, "%d waypoints after the cancel" % (w1 - w0)
            assert paths and paths[-1] == 0, paths[-3:]
            n = len(watcher.statuses)
            goal(3.0, 3.0)
            wait_status("MOVING", n)
            n = len(watcher.statuses)
            odom_pub.publish(_odom(3.1, 3.15))  # 0.18 m from the goal, in another cell
            wait_status("GOAL_REACHED", n)
            assert proc.poll() is None
    finally:
        path_sub.unregister()
        goal_pub.unregister()
        cancel_pub.unregister()


def _slotted_map():
    """A 15 x 11 m hall at 0.1 m (a ROS-like map), split by a wall at x = 75 cells with a slot
    0.3 m wide (rows 18..20) and a doorway 2 m wide (rows 46..65); all known."""
    from nav_msgs.msg import OccupancyGrid
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.header.stamp = rospy.Time.now()
    w, h = 150, 110
    m.info.width, m.info.height, m.info.resolution = w, h, 0.1
    m.info.origin.orientation.w = 1.0

    def occupied(x, y):
        if x in (0, w - 1) or y in (0, h - 1):
            return True
        return x == 75 and not (18 <= y <= 20) and not (46 <= y <= 65)
    m.data = [100 if occupied(x, y) else 0 for y in range(h) for x in range(w)]
    return m


def _clearance(m, path):
    """The least distance (m) from `path`'s points, sampled every 2 cm, to an occupied cell's
    centre of map `m`, leaving out the first and last 0.3 m round the robot and the goal."""
    res, w = m.info.resolution, m.info.width
    occ = [((i % w + 0.5) * res, (i // w + 0.5) * res) for i, v in enumerate(m.data) if v == 100]
    ends = [path[0], path[-1]]
    least = float("inf")
    for (x0, y0), (x1, y1) in zip(path, path[1:]):
        n = max(1, int(((x1 - x0) ** 2 + (y1 - y0) ** 2) ** 0.5 / 0.02 + 0.999))
        for k in range(n + 1):
            x, y = x0 + (x1 - x0) * k / n, y0 + (y1 - y0) * k / n
            if any((x - ex) ** 2 + (y - ey) ** 2 <= 0.3 ** 2 for ex, ey in ends):
                continue
            least = min(least, min((x - ox) ** 2 + (y - oy) ** 2 for ox, oy in occ) ** 0.5)
    return least


def test_a_robot_radius_keeps_the_path_clear_of_walls(watcher):
    """Navigation, bridge alone, on a 0.1 m map whose wall has a 0.3 m slot on the straight line
    to the goal: with ~robot_radius 0 the path goes through the slot; with 0.3 it keeps 0.3 m
    (less half a cell's diagonal) from every wall and takes the 2 m doorway."""
    from geometry_msgs.msg import PoseStamped
    from nav_msgs.msg import Path
    paths = []
    path_sub = rospy.Subscriber(
        "/cogniplan/path", Path, lambda m: paths.append([(p.pose.position.x, p.pose.position.y) for p in m.poses]),
        queue_size=10)
    goal_pub = rospy.Publisher("/goal", PoseStamped, queue_size=1, latch=True)
    hall = _slotted_map()
    clear = {}
    try:
        for radius in ("0.0", "0.3"):
            del paths[:]
            with bridge_alone(watcher, SERVER, "launch-radius-%s.log" % radius, "task:=navigate",
                              "planner:=astar", "robot_radius:=" + radius) as (proc, map_pub, odom_pub):
                time.sleep(1.0)
                map_pub.publish(hall)
                odom_pub.publish(_odom(2.05, 2.05))
                g = PoseStamped()
                g.header.frame_id = "map"
                g.header.stamp = rospy.Time.now()
                g.pose.position.x, g.pose.position.y = 13.05, 2.05
                g.pose.orientation.w = 1.0
                goal_pub.publish(g)
                t0 = time.monotonic()
                while time.monotonic() - t0 < 20 and not any(len(p) >= 2 for p in paths):
                    time.sleep(0.1)
                got = [p for p in paths if len(p) >= 2]
                assert got, "no path with robot_radius %s; statuses %s" % (radius, watcher.statuses[-3:])
                clear[radius] = _clearance(hall, got[-1])
                assert proc.poll() is None
    finally:
        path_sub.unregister()
        goal_pub.unregister()
    assert clear["0.0"] < 0.15, clear
    assert clear["0.3"] >= 0.3 - 0.05 * 2 ** 0.5, clear
