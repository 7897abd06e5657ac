#!/usr/bin/python3
"""A 2-D simulated robot: the ROS face of the cogniplan server's simulator.

It starts an episode (Simulator Reset on a generated map), then for each /way_point it steps the
server's simulator to that waypoint's cell (Step with waypoint) and publishes the new belief as
/map (OccupancyGrid, latched), the pose as /state_estimation (Odometry) and TF map->base_link,
and the episode state as /sim/state (std_msgs/String, JSON, latched). The robot's world and its
LiDAR live in the server.

Every published state carries one stamp T (map, odometry and TF alike). A waypoint is only used
when its header.stamp >= T, i.e. when it was planned on the current belief and pose; older
(re-published or in-flight) waypoints are dropped. The bridge stamps its outputs with
min(map stamp, pose stamp).

Params: ~server (http://127.0.0.1:8080), ~map_kind (room|tunnel|outdoor), ~seed, ~task
(explore|navigate), ~max_steps (0 = map default), ~frame_id (map), ~child_frame_id (base_link),
~publish_goal (true; navigation: the episode goal on /goal), ~run_id (echoed in /sim/state),
~timeout (s per HTTP request).
"""
import json
import math
import sys
import threading
import time
import os

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import rospy  # noqa: E402
from geometry_msgs.msg import PointStamped, PoseStamped, TransformStamped  # noqa: E402
from nav_msgs.msg import OccupancyGrid, Odometry  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from cogniplan_http import CogniplanHttp, ServerError, Unreachable  # noqa: E402

try:
    import tf2_ros
except ImportError:  # TF is optional
    tf2_ros = None


def yaw_quat(yaw):
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


class SimRobot:
    def __init__(self):
        self.server = rospy.get_param("~server", "http://127.0.0.1:8080")
        self.map_kind = rospy.get_param("~map_kind", "room")
        self.seed = int(rospy.get_param("~seed", 1))
        self.task = rospy.get_param("~task", "explore")
        self.max_steps = int(rospy.get_param("~max_steps", 0))
        self.frame = rospy.get_param("~frame_id", "map")
        self.child_frame = rospy.get_param("~child_frame_id", "base_link")
        self.publish_goal = bool(rospy.get_param("~publish_goal", True))
        self.run_id = str(rospy.get_param("~run_id", ""))
        self.api = CogniplanHttp(self.server, float(rospy.get_param("~timeout", 10.0)))

        self.map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
        self.odom_pub = rospy.Publisher("/state_estimation", Odometry, queue_size=5, latch=True, tcp_nodelay=True)
        self.state_pub = rospy.Publisher("/sim/state", String, queue_size=10, latch=True)
        self.goal_pub = rospy.Publisher("/goal", PoseStamped, queue_size=1, latch=True)
        self.tf = tf2_ros.TransformBroadcaster() if tf2_ros else None

        self.session = None
        self.state = None
        self.grid = None  # (width, height, resolution, ox, oy)
        self.goal = None
        self.yaw = 0.0
        self.stamp = rospy.Time(0)
        self.rejected = 0
        self.ignored_stale = 0
        self.last_error = ""
        self.pending = None
        self.cv = threading.Condition()
        rospy.Subscriber("/way_point", PointStamped, self.on_waypoint, queue_size=1, tcp_nodelay=True)

    # ------------------------------------------------------------------ server calls
    def reset(self):
        delay = 0.25
        req = {"map_kind": self.map_kind, "seed": self.seed, "task": self.task, "max_steps": self.max_steps}
        while not rospy.is_shutdown():
            try:
                r = self.api.sim_reset(req)
                break
            except (Unreachable, ServerError) as e:
                if isinstance(e, ServerError) and not e.retryable:
                    rospy.logfatal("simulator reset rejected: %s", e)
                    self.publish_state(error="reset rejected: %s" % e)
                    raise
                rospy.logwarn("simulator reset failed (%s); retrying in %.2f s", e, delay)
                self.publish_state(error="server unreachable: %s; retrying in %.2f s" % (e, delay))
                rospy.sleep(delay)
                delay = min(delay * 2, 5.0)
        else:
            return
        self.session = r["state"]["session"]
        self.state = r["state"]
        self.goal = r.get("goal")
        rospy.loginfo("episode %s: %s seed %d task %s, %dx%d @ %.2f m, start %s goal %s",
                      self.session, self.map_kind, self.seed, self.task, r["width"], r["height"],
                      r["resolution"], r["start"], self.goal)
        self.observe_and_publish()

    def observe_and_publish(self):
        o = self.api.sim_observe(self.session, belief=True)
        self.state = o["state"]
        b = o["belief"]
        self.grid = (b["width"], b["height"], b["resolution"], b["origin"]["x"], b["origin"]["y"])
        self.stamp = rospy.Time.now()
        m = OccupancyGrid()
        m.header.stamp = self.stamp
        m.header.frame_id = self.frame
        m.info.map_load_time = self.stamp
        m.info.width, m.info.height, m.info.resolution = b["width"], b["height"], b["resolution"]
        m.info.origin.position.x = b["origin"]["x"]
        m.info.origin.position.y = b["origin"]["y"]
        m.info.origin.orientation.w = 1.0
        m.data = b["data"]
        self.map_pub.publish(m)
        self.publish_pose()
        if self.goal is not None and self.publish_goal:
            g = PoseStamped()
            g.header.stamp = self.stamp
            g.header.frame_id = self.frame
            g.pose.position.x, g.pose.position.y = self.cell_centre(self.goal["x"], self.goal["y"])
            g.pose.orientation.w = 1.0
            self.goal_pub.publish(g)
        self.publish_state()

    def cell_centre(self, cx, cy):
        _, _, res, ox, oy = self.grid
        return ox + (cx + 0.5) * res, oy + (cy + 0.5) * res

    def publish_pose(self):
        x, y = self.cell_centre(self.state["robot"]["x"], self.state["robot"]["y"])
        q = yaw_quat(self.yaw)
        od = Odometry()
        od.header.stamp = self.stamp
        od.header.frame_id = self.frame
        od.child_frame_id = self.child_frame
        od.pose.pose.position.x, od.pose.pose.position.y = x, y
        (od.pose.pose.orientation.x, od.pose.pose.orientation.y,
         od.pose.pose.orientation.z, od.pose.pose.orientation.w) = q
        self.odom_pub.publish(od)
        if self.tf:
            t = TransformStamped()
            t.header.stamp = self.stamp
            t.header.frame_id = self.frame
            t.child_frame_id = self.child_frame
            t.transform.translation.x, t.transform.translation.y = x, y
            (t.transform.rotation.x, t.transform.rotation.y,
             t.transform.rotation.z, t.transform.rotation.w) = q
            self.tf.sendTransform(t)

    def publish_state(self, error=None):
        if error is not None:
            self.last_error = error
        d = dict(self.state or {})
        d.update(run_id=self.run_id, map_kind=self.map_kind, seed=self.seed, task=self.task,
                 goal=self.goal, rejected_waypoints=self.rejected, stale_waypoints=self.ignored_stale,
                 error=self.last_error, stamp=self.stamp.to_sec())
        self.state_pub.publish(String(data=json.dumps(d)))

    # ------------------------------------------------------------------ waypoints
    def on_waypoint(self, msg):
        with self.cv:
            self.pending = msg
            self.cv.notify()

    def run(self):
        self.reset()
        while not rospy.is_shutdown():
            with self.cv:
                while self.pending is None and not rospy.is_shutdown():
                    self.cv.wait(0.5)
                msg, self.pending = self.pending, None
            if msg is None or self.state is None or self.state["done"]:
                continue
            if msg.header.stamp < self.stamp:
                self.ignored_stale += 1
                continue
            _, _, res, ox, oy = self.grid
            cx = int(math.floor((msg.point.x - ox) / res))
            cy = int(math.floor((msg.point.y - oy) / res))
            r = self.state["robot"]
            if (cx, cy) == (r["x"], r["y"]):
                continue
            px, py = self.cell_centre(r["x"], r["y"])
            try:
                self.state = self.api.sim_step(self.session, waypoint=(cx, cy))
                self.last_error = ""
                self.yaw = math.atan2(msg.point.y - py, msg.point.x - px)
            except ServerError as e:
                self.rejected += 1
                rospy.logerr("simulator rejected waypoint cell (%d, %d) from robot (%d, %d): %s",
                             cx, cy, r["x"], r["y"], e)
                self.publish_state(error="waypoint rejected: %s" % e)
                continue
            except Unreachable as e:
                rospy.logwarn("simulator step failed: %s", e)
                self.publish_state(error="server unreachable: %s" % e)
                rospy.sleep(0.5)
                continue
            try:
                self.observe_and_publish()
            except (Unreachable, ServerError) as e:
                rospy.logwarn("observe failed: %s", e)
                self.publish_state(error="observe failed: %s" % e)
            if self.state["done"]:
                rospy.loginfo("episode done: %s after %d steps, explored %.4f, travel %.1f m",
                              self.state["status"], self.state["steps"], self.state["explored_rate"],
                              self.state["travel_m"])

    def close(self):
        if self.session:
            self.api.sim_close(self.session)


def main():
    rospy.init_node("sim_robot")
    node = SimRobot()
    rospy.on_shutdown(node.close)
    try:
        node.run()
    except rospy.ROSInterruptException:
        pass


if __name__ == "__main__":
    main()
