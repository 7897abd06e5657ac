#!/usr/bin/python3
"""ROS 1 bridge to the cogniplan planning service (HTTP/JSON stream API).

Subscribes: ~map_topic (nav_msgs/OccupancyGrid, default /map), the robot pose (~pose_source:
odom -> nav_msgs/Odometry on ~pose_topic, default /state_estimation; pose ->
geometry_msgs/PoseStamped on ~pose_topic, default /robot_pose; tf -> ~map_frame -> ~robot_frame),
and for navigation ~goal_topic (geometry_msgs/PoseStamped, default /goal) and ~cancel_topic
(std_msgs/Empty, default /cogniplan/cancel: drops the goal and sends the robot's own pose as
/way_point, so a waypoint follower stops there; no waypoint until a new goal, and an answer
still on its way is dropped). The
server answers GOAL_REACHED within ~goal_tolerance m (0.25) of the goal, when no known obstacle
lies between. With ~robot_radius (m, 0 = a point robot) the server plans on the map with known
obstacles grown by it, so paths through known space keep that clearance from walls.

Streams (map, pose[, goal]) to the server (POST /v1/streams, then /v1/streams/{id}) at most at
~rate Hz, when the inputs changed. The map's cells go as a PNG encoded once per map message
(grid_wire.py: the measured 4000 x 4000 map is 95 kB, not 64 MB of JSON), classified here with
the server's rule: <= ~free_threshold (19) free, >= ~occupied_threshold (65) occupied, -1 and
anything between unknown. It publishes:
  /way_point (geometry_msgs/PointStamped, map frame), /cogniplan/path (nav_msgs/Path),
  /cogniplan/status (std_msgs/String: the server status, e.g. MOVING, or "ERROR ..."),
  /runtime (std_msgs/Float32, round-trip ms), and with ~n_predictions > 0
  /cogniplan/uncertainty (OccupancyGrid, P(free)*100) and /cogniplan/predicted_map (the first
  predicted layout); with ~publish_graph, /cogniplan/graph (visualization_msgs/MarkerArray).
Output stamps are the stamp of the pose the decision was made from (now, when the pose has none):
the robot's time, not the map's (a static map_server map is stamped when it was loaded, and TF
lookups at such a stamp fail).

When the server is down, slow or overloaded: exponential back-off (~backoff_min .. ~backoff_max
s), the last waypoint keeps being published at ~rate, and the status topic says so. A lost stream
(404, e.g. server restarted) is reopened; a 404 when opening one (a wrong ~server URL) backs off
too. A map whose size, resolution or origin changed (a SLAM map growing) gets a new stream, since
the server keeps one lattice per stream.

The old waypoint stops being republished when the server answers without one (goal reached,
exploration complete, no path), when a request is rejected (robot outside the map or in an
obstacle, ...), when the inputs are invalid (non-finite numbers, a rotated map origin, cells that
are not -1 or 0..100, a cell count that is not width x height: the status
says "ERROR invalid input: ..." and nothing is sent until they change), when the TF pose is lost
(~pose_source tf) and when the pose is older than ~pose_timeout s (0, the default: no limit; a pose
source that publishes only on motion, such as amcl_pose, needs 0). Poses and goals in another frame
than the map's are used as map coordinates, with a warning.
"""
import math
import os
import sys
import threading
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import rospy  # noqa: E402
from geometry_msgs.msg import Point, PointStamped, PoseStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry, Path  # noqa: E402
from std_msgs.msg import ColorRGBA, Empty, Float32, String  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from cogniplan_http import CogniplanHttp, ServerError, Unreachable  # noqa: E402
import base64  # noqa: E402

from grid_wire import LAYOUT_CELLS, PERCENT, BadCells, check_thresholds, grid_cells, grid_json  # noqa: E402


def quat_yaw(q):
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


class Bridge:
    def __init__(self):
        p = rospy.get_param
        self.api = CogniplanHttp(p("~server", "http://127.0.0.1:8080"), float(p("~timeout", 5.0)))
        self.planner = p("~planner", "")
        self.task = p("~task", "explore")
        if self.task not in ("explore", "navigate"):
            raise ValueError("~task must be explore or navigate, not %r" % self.task)
        self.n_pred = int(p("~n_predictions", 0))
        self.rate = float(p("~rate", 10.0))
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise ValueError("~rate must be a number of plans per second > 0, not %r" % p("~rate"))
        self.pose_timeout = float(p("~pose_timeout", 0.0))
        if not (math.isfinite(self.pose_timeout) and self.pose_timeout >= 0):
            raise ValueError("~pose_timeout must be seconds >= 0 (0: no limit), not %r" % p("~pose_timeout"))
        self.publish_graph = bool(p("~publish_graph", False))
        # Navigation: the server answers GOAL_REACHED within this many metres of the goal (a
        # robot stops near its waypoints, seldom in the goal's very cell; 0: that cell only).
        self.goal_tolerance = p("~goal_tolerance", 0.25)
        if isinstance(self.goal_tolerance, bool) or not isinstance(self.goal_tolerance, (int, float)) \
                or not (math.isfinite(self.goal_tolerance) and self.goal_tolerance >= 0):
            raise ValueError("~goal_tolerance must be metres >= 0 (0: the goal's cell only), not %r"
                             % (self.goal_tolerance,))
        # The robot's radius (m): the server plans on the map with known obstacles grown by it, so
        # paths through known space keep that clearance from walls (0: a point robot).
        self.robot_radius = p("~robot_radius", 0.0)
        if isinstance(self.robot_radius, bool) or not isinstance(self.robot_radius, (int, float)) \
                or not (math.isfinite(self.robot_radius) and self.robot_radius >= 0):
            raise ValueError("~robot_radius must be metres >= 0 (0: a point robot), not %r"
                             % (self.robot_radius,))
        # The map's cells travel as a PNG classified here, with the server's rule: <= ~free_threshold
        # free, >= ~occupied_threshold occupied, -1 and anything between unknown.
        self.free_max, self.occupied_min = check_thresholds(p("~free_threshold", 0), p("~occupied_threshold", 0))
        self.grid_of = None  # the map message self.grid was encoded from
        self.grid = None  # its JSON grid, or a BadCells saying why it has none
        # The server's deadline below our own timeout: a request we gave up on is then given up
        # on by the server too (a stream it opened for us is closed again; an HTTP/1 server
        # cannot tell that we hung up).
        limit_ms = int(self.api.timeout * 800)
        self.deadline_ms = int(p("~deadline_ms", 0)) or limit_ms
        if self.deadline_ms > limit_ms:
            rospy.logwarn("cogniplan: ~deadline_ms %d is longer than 0.8 x ~timeout; requests the bridge gives up on "
                          "keep the server busy, and a stream opened then stays until it idles out", self.deadline_ms)
        self.backoff_min = float(p("~backoff_min", 0.25))
        self.backoff_max = float(p("~backoff_max", 5.0))
        # Plan only when the map and the pose have the same stamp (a simulator that publishes
        # both per step); off for real robots.
        self.match_stamps = bool(p("~match_stamps", False))
        self.pose_source = p("~pose_source", "odom")
        self.map_frame_param = p("~map_frame", "")
        self.robot_frame = p("~robot_frame", "base_link")

        self.lock = threading.Lock()
        self.wake = threading.Event()
        self.map = None
        self.pose = None  # (x, y, yaw, stamp)
        self.pose_frame = ""
        self.pose_rx = 0.0  # time.monotonic() of the last pose
        self.pose_lost = ""  # why the TF pose is missing ("" when it is there)
        self.goal = None  # (x, y)
        self.goal_frame = ""
        self.cancelled = False  # the goal was dropped on ~cancel_topic (until a new one comes)
        self.cancels = 0  # cancels so far: an answer planned before one is dropped
        # Held while a decision's outputs or a cancel's stop waypoint are published, so that no
        # answer planned before a cancel goes out after its stop.
        self.out_lock = threading.Lock()
        self.version = 0  # bumped by every new input
        self.planned_version = -1
        self.stream = None
        self.stream_shape = None  # the (width, height, resolution, origin x, y) of the stream's grid
        self.stream_lock = threading.Lock()  # held while a stream is opened or closed
        self.closed = False
        self.mismatch_since = None  # since when the map's and the pose's stamps differ
        self.failures = 0
        self.next_try = 0.0
        self.last_wp = None
        self.last_path = None
        self.last_status = ""

        self.wp_pub = rospy.Publisher("/way_point", PointStamped, queue_size=5, tcp_nodelay=True)
        self.path_pub = rospy.Publisher("/cogniplan/path", Path, queue_size=1, latch=True)
        self.status_pub = rospy.Publisher("/cogniplan/status", String, queue_size=10, latch=True)
        self.runtime_pub = rospy.Publisher("/runtime", Float32, queue_size=5)
        if self.n_pred > 0:
            self.unc_pub = rospy.Publisher("/cogniplan/uncertainty", OccupancyGrid, queue_size=1, latch=True)
            self.pred_pub = rospy.Publisher("/cogniplan/predicted_map", OccupancyGrid, queue_size=1, latch=True)
        if self.publish_graph:
            self.graph_pub = rospy.Publisher("/cogniplan/graph", MarkerArray, queue_size=1, latch=True)

        rospy.Subscriber(p("~map_topic", "/map"), OccupancyGrid, self.on_map, queue_size=1, buff_size=2 ** 24)
        if self.pose_source == "odom":
            rospy.Subscriber(p("~pose_topic", "/state_estimation"), Odometry, self.on_odom, queue_size=1,
                             tcp_nodelay=True)
        elif self.pose_source == "pose":
            rospy.Subscriber(p("~pose_topic", "/robot_pose"), PoseStamped, self.on_pose, queue_size=1,
                             tcp_nodelay=True)
        elif self.pose_source == "tf":
            import tf2_ros
            self.tf_buf = tf2_ros.Buffer()
            self.tf_listener = tf2_ros.TransformListener(self.tf_buf)
        else:
            raise ValueError("~pose_source must be odom, pose or tf, not %r" % self.pose_source)
        if self.task == "navigate":
            rospy.Subscriber(p("~goal_topic", "/goal"), PoseStamped, self.on_goal, queue_size=1)
            rospy.Subscriber(p("~cancel_topic", "/cogniplan/cancel"), Empty, self.on_cancel, queue_size=1)

    # ------------------------------------------------------------------ inputs
    def on_map(self, msg):
        with self.lock:
            self.map = msg
            self.version += 1
        self.wake.set()

    def set_pose(self, x, y, yaw, stamp, frame=""):
        with self.lock:
            self.pose = (x, y, yaw, stamp)
            self.pose_frame = frame
            self.pose_rx = time.monotonic()
            self.version += 1
        self.wake.set()

    def on_odom(self, msg):
        p = msg.pose.pose
        self.set_pose(p.position.x, p.position.y, quat_yaw(p.orientation), msg.header.stamp, msg.header.frame_id)

    def on_pose(self, msg):
        p = msg.pose
        self.set_pose(p.position.x, p.position.y, quat_yaw(p.orientation), msg.header.stamp, msg.header.frame_id)

    def poll_tf(self):
        if self.map is None:
            return
        frame = self.map_frame_param or self.map.header.frame_id or "map"
        try:
            t = self.tf_buf.lookup_transform(frame, self.robot_frame, rospy.Time(0))
        except Exception as e:  # noqa: BLE001 (tf2 raises several types)
            rospy.logwarn_throttle(5.0, "no TF %s -> %s: %s", frame, self.robot_frame, e)
            self.pose_lost = "no TF %s -> %s: %s" % (frame, self.robot_frame, str(e).splitlines()[0][:160])
            return
        self.pose_lost = ""
        tr = t.transform
        old = self.pose
        if old is None or old[3] != t.header.stamp:
            self.set_pose(tr.translation.x, tr.translation.y, quat_yaw(tr.rotation), t.header.stamp, frame)

    def on_goal(self, msg):
        with self.lock:
            g = (msg.pose.position.x, msg.pose.position.y)
            self.goal_frame = msg.header.frame_id
            if g != self.goal:
                self.goal = g
                self.version += 1
            self.cancelled = False
        self.wake.set()

    def on_cancel(self, _msg):
        with self.out_lock:
            with self.lock:
                if self.goal is None:
                    return
                self.goal = None
                self.cancelled = True
                self.cancels += 1
                self.version += 1
                pose, m = self.pose, self.map
            rospy.loginfo("cogniplan: goal cancelled; waiting for a new one")
            stop = None
            if pose is not None and m is not None:
                # A waypoint follower drives on to the last waypoint it got: send it where it is
                # (and repeat that, not the old waypoint, while the bridge backs off).
                stop = PointStamped()
                stop.header.stamp = rospy.Time.now()
                stop.header.frame_id = self.frame_of(m)
                stop.point.x, stop.point.y = pose[0], pose[1]
                self.wp_pub.publish(stop)
            self.last_wp = stop
        self.wake.set()

    # ------------------------------------------------------------------ outputs
    def status(self, text):
        self.last_status = text
        self.status_pub.publish(String(data=text))

    def status_once(self, text):
        """A status published when it changes (waiting states, repeated until the inputs do)."""
        if self.last_status != text:
            self.status(text)

    def republish(self):
        if self.last_wp is not None:
            self.wp_pub.publish(self.last_wp)

    def frame_of(self, m):
        return self.map_frame_param or m.header.frame_id or "map"

    def grid_msg(self, header, w, h, res, origin, data):
        g = OccupancyGrid()
        g.header = header
        g.info.width, g.info.height, g.info.resolution = w, h, res
        g.info.origin.position.x, g.info.origin.position.y = origin["x"], origin["y"]
        g.info.origin.orientation.w = 1.0
        g.info.map_load_time = header.stamp
        g.data = data
        return g

    def publish_result(self, r, m, stamp, rtt_ms):
        frame = self.frame_of(m)
        self.runtime_pub.publish(Float32(data=rtt_ms))
        path = Path()
        path.header.stamp = stamp
        path.header.frame_id = frame
        for pt in r.get("path", []):
            ps = PoseStamped()
            ps.header = path.header
            ps.pose.position.x, ps.pose.position.y = pt["x"], pt["y"]
            ps.pose.orientation.w = 1.0
            path.poses.append(ps)
        self.path_pub.publish(path)
        self.last_path = path
        if r.get("waypoint") is not None:
            wp = PointStamped()
            wp.header.stamp = stamp
            wp.header.frame_id = frame
            wp.point.x, wp.point.y = r["waypoint"]["x"], r["waypoint"]["y"]
            self.last_wp = wp
            self.wp_pub.publish(wp)
        else:
            # Goal reached, exploration complete, no path: the old waypoint would pull the robot
            # back to an intermediate point.
            self.last_wp = None
        pred = r.get("prediction")
        if self.n_pred > 0 and pred:
            # Asked for as PNGs (extras.png): 0.8 MB, not 251 MB of JSON on a 4000x4000 map.
            def publish(pub, g, table, from_array):
                if g.get("png_base64"):
                    w, h, data = grid_cells(base64.b64decode(g["png_base64"]), table)
                    if (w, h) != (g["width"], g["height"]):
                        raise ValueError("a %dx%d PNG for a %dx%d grid" % (w, h, g["width"], g["height"]))
                else:  # a server without extras.png
                    data = from_array(g)
                pub.publish(self.grid_msg(path.header, g["width"], g["height"], g["resolution"], g["origin"], data))

            try:
                if pred.get("probability"):
                    publish(self.unc_pub, pred["probability"], PERCENT,
                            lambda g: [max(0, min(100, int(round(v * 100.0)))) for v in g["p_free"]])
                if pred.get("layouts"):
                    publish(self.pred_pub, pred["layouts"][0], LAYOUT_CELLS, lambda g: g["data"])
            except (ValueError, KeyError, TypeError) as e:
                rospy.logerr_throttle(10.0, "cogniplan: the prediction in the answer cannot be read: %s", e)
        if self.publish_graph and r.get("graph"):
            self.graph_pub.publish(self.graph_markers(r["graph"], path.header))
        self.status(r["status"])

    def graph_markers(self, g, header):
        nodes = Marker(header=header, ns="cogniplan_nodes", id=0, type=Marker.SPHERE_LIST, action=Marker.ADD)
        nodes.scale.x = nodes.scale.y = nodes.scale.z = 0.3
        nodes.pose.orientation.w = 1.0
        edges = Marker(header=header, ns="cogniplan_edges", id=1, type=Marker.LINE_LIST, action=Marker.ADD)
        edges.scale.x = 0.04
        edges.pose.orientation.w = 1.0
        edges.color = ColorRGBA(0.5, 0.5, 0.5, 0.6)
        ns = g["nodes"]
        umax = max([n["utility"] for n in ns] + [1])
        for i, n in enumerate(ns):
            p = Point(n["position"]["x"], n["position"]["y"], 0.0)
            nodes.points.append(p)
            if i == g.get("robot_node"):
                c = ColorRGBA(0.0, 0.3, 1.0, 1.0)
            elif n["visited"]:
                c = ColorRGBA(0.6, 0.6, 0.6, 1.0)
            else:
                u = n["utility"] / float(umax)
                c = ColorRGBA(1.0, 1.0 - u, 0.0, 1.0)
            nodes.colors.append(c)
            for j in n["neighbours"]:
                if j > i and j < len(ns):
                    q = ns[j]["position"]
                    edges.points.extend([p, Point(q["x"], q["y"], 0.0)])
        return MarkerArray(markers=[nodes, edges])

    # ------------------------------------------------------------------ planning
    def encoded(self, m):
        """The JSON grid of map message `m`, encoded once per message (a pose change reuses it),
        or the BadCells that says why it has none."""
        if self.grid_of is not m:
            try:
                self.grid = grid_json(m, self.free_max, self.occupied_min)
            except ValueError as e:  # BadCells, or a cell count that does not match
                self.grid = BadCells(str(e))
            self.grid_of = m
        return self.grid

    def request(self, m, pose, goal):
        req = {
            "grid": self.encoded(m),
            "pose": {"x": pose[0], "y": pose[1], "yaw": pose[2]},
            "task": self.task,
            "planner": self.planner,
            "n_predictions": self.n_pred,
            "extras": {"predictions": self.n_pred > 0, "probability": self.n_pred > 0,
                       "graph": self.publish_graph, "png": True},
            "deadline_ms": self.deadline_ms,
            "robot_radius": float(self.robot_radius),
        }
        if goal is not None:
            req["goal"] = {"x": goal[0], "y": goal[1]}
            req["goal_tolerance"] = float(self.goal_tolerance)
        return req

    def fail(self, why):
        self.failures += 1
        delay = min(self.backoff_max, self.backoff_min * 2 ** (self.failures - 1))
        self.next_try = time.monotonic() + delay
        kept = "keeping last waypoint" if self.last_wp is not None else "no waypoint yet"
        msg = "ERROR %s; retry %d in %.2f s; %s" % (why, self.failures, delay, kept)
        rospy.logwarn_throttle(2.0, "cogniplan: %s", msg)
        self.status(msg)

    def invalid_input(self, m, pose, goal):
        """Why the inputs cannot be planned on as they are (None when they can)."""
        info = m.info
        o = info.origin
        if not all(math.isfinite(v) for v in (info.resolution, o.position.x, o.position.y)):
            return "the map's resolution or origin is not finite (%r, %r, %r)" % (
                info.resolution, o.position.x, o.position.y)
        q = o.orientation
        if any(not math.isfinite(v) for v in (q.x, q.y, q.z, q.w)) or abs(quat_yaw(q)) > 1e-6 or abs(q.x) + abs(q.y) > 1e-6:
            return "the map's origin is rotated (the server takes axis-aligned maps only)"
        if not all(math.isfinite(v) for v in pose[:3]):
            return "the pose is not finite (%r, %r, yaw %r)" % pose[:3]
        if goal is not None and not all(math.isfinite(v) for v in goal):
            return "the goal is not finite (%r, %r)" % goal
        grid = self.encoded(m)
        if isinstance(grid, BadCells):
            return str(grid)
        return None

    def warn_frames(self, m, pose_frame, goal_frame):
        frame = self.frame_of(m)
        if m.header.frame_id and m.header.frame_id != frame:
            rospy.logwarn_throttle(30.0, "cogniplan: the map is in frame '%s', ~map_frame is '%s': outputs use '%s'",
                                   m.header.frame_id, frame, frame)
        for what, f in (("pose", pose_frame), ("goal", goal_frame)):
            if f and f.lstrip("/") != frame.lstrip("/"):
                rospy.logwarn_throttle(30.0, "cogniplan: the %s is in frame '%s', the map in '%s': it is used as map "
                                       "coordinates (use ~pose_source:=tf, or publish it in '%s')", what, f, frame, frame)

    def plan_once(self):
        with self.lock:
            m, pose, goal, version = self.map, self.pose, self.goal, self.version
            pose_frame, goal_frame, pose_rx = self.pose_frame, self.goal_frame, self.pose_rx
            cancels = self.cancels
        if m is None or pose is None:
            rospy.loginfo_throttle(5.0, "cogniplan: waiting for map and pose")
            self.status_once("WAITING for map and pose")
            return
        if self.task == "navigate" and goal is None:
            if self.last_wp is not None or self.last_path is not None:
                # Cancelled (on_cancel sent the robot's own pose as its last waypoint): no more
                # waypoints, and RViz drops the old path.
                self.last_wp = None
                self.last_path = None
                empty = Path()
                empty.header.stamp = rospy.Time.now()
                empty.header.frame_id = self.frame_of(m)
                self.path_pub.publish(empty)
            self.status_once("WAITING for goal (the last one was cancelled)" if self.cancelled else "WAITING for goal")
            return
        if self.pose_lost:
            self.last_wp = None
            self.status_once("ERROR %s" % self.pose_lost)
            return
        if self.pose_timeout > 0 and time.monotonic() - pose_rx > self.pose_timeout:
            self.last_wp = None
            self.status_once("WAITING for pose (none for more than ~pose_timeout %.1f s)" % self.pose_timeout)
            return
        if version == self.planned_version:
            return
        if self.match_stamps and m.header.stamp != pose[3]:
            # Map and pose of one simulator step arrive one after the other: say so only when
            # they stay apart.
            if self.mismatch_since is None:
                self.mismatch_since = time.monotonic()
            elif time.monotonic() - self.mismatch_since > 1.0:
                self.status_once("WAITING for a map and pose with the same stamp (~match_stamps)")
            return
        self.mismatch_since = None
        why = self.invalid_input(m, pose, goal)
        if why is not None:
            # Not the server's fault and not retried (no back-off) until the inputs change.
            self.planned_version = version
            self.last_wp = None
            rospy.logerr_throttle(2.0, "cogniplan: invalid input: %s", why)
            self.status("ERROR invalid input: %s" % why)
            return
        self.warn_frames(m, pose_frame, goal_frame)
        stamp = pose[3] if not pose[3].is_zero() else rospy.Time.now()
        req = self.request(m, pose, goal)
        shape = (m.info.width, m.info.height, m.info.resolution, m.info.origin.position.x, m.info.origin.position.y)
        t0 = time.monotonic()
        opening = False
        try:
            with self.stream_lock:
                if self.closed:
                    return
                if self.stream is not None and shape != self.stream_shape:
                    rospy.loginfo("cogniplan: the map is now %dx%d at %.4f m, origin (%.2f, %.2f): a new stream "
                                  "(the server keeps one lattice per stream)", *shape)
                    self.api.stream_close(self.stream)
                    self.stream = None
                opening = self.stream is None
                if opening:
                    r = self.api.stream_open(req)
                    self.stream = r.get("session") or None
                    self.stream_shape = shape
                    rospy.loginfo("cogniplan: stream %s opened (planner %s)", self.stream, r.get("planner"))
                else:
                    r = self.api.stream_step(self.stream, req)
        except Unreachable as e:
            self.fail("server unreachable: %s" % e)
            return
        except ServerError as e:
            if opening and e.http_status == 404:
                # No stream route at all: a wrong ~server URL (a path after the host?).
                self.fail("no cogniplan stream API at %s (404 on POST /v1/streams): is ~server the server's "
                          "base URL?" % self.api.base)
                return
            if e.http_status == 404 or e.kind == "no_session":
                rospy.logwarn("cogniplan: stream %s lost (%s); reopening", self.stream, e)
                self.stream = None
                self.next_try = 0.0
                self.status("ERROR stream lost; reopening")
                return
            if e.retryable:
                self.fail("server busy/unavailable: %s" % e)
                return
            # A rejected request (e.g. pose outside the map): not retried until the inputs change,
            # and the old waypoint is not sent again.
            self.planned_version = version
            self.last_wp = None
            rospy.logerr_throttle(2.0, "cogniplan: request rejected: %s", e)
            self.status("ERROR request rejected: %s" % e)
            return
        rtt = (time.monotonic() - t0) * 1000.0
        self.failures = 0
        self.planned_version = version
        with self.out_lock:
            with self.lock:
                cancelled = self.cancels != cancels
            if cancelled:
                return  # the goal was cancelled while this answer was on its way
            self.publish_result(r, m, stamp, rtt)

    def spin(self):
        period = 1.0 / self.rate
        last = 0.0
        while not rospy.is_shutdown():
            self.wake.wait(period)
            self.wake.clear()
            if self.pose_source == "tf":
                self.poll_tf()
            now = time.monotonic()
            if now - last < period:  # at most ~rate plans per second
                time.sleep(period - (now - last))
            now = time.monotonic()
            if now < self.next_try:
                self.republish()
                continue
            last = now
            before = self.planned_version
            self.plan_once()
            if self.planned_version == before:  # nothing new planned: keep the robot going
                self.republish()

    def close(self):
        with self.stream_lock:
            self.closed = True  # no stream is opened after this
            if self.stream:
                self.api.stream_close(self.stream)
                self.stream = None


def main():
    rospy.init_node("cogniplan_bridge")
    try:
        b = Bridge()
    except ValueError as e:
        rospy.logfatal("cogniplan: %s", e)
        sys.exit(2)
    rospy.on_shutdown(b.close)
    b.spin()


if __name__ == "__main__":
    main()
