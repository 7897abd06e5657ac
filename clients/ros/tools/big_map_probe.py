#!/usr/bin/python3
"""Latency of the bridge on a SLAM-size map: odometry published -> /way_point received.

Publishes one N x N map at 0.05 m (default 4000, gmapping's size; a building of up to 60 x 40 m
with walls every 8 m in the middle, the rest unknown), then eight odometry messages 0.5 s apart,
and prints the time from each to the bridge's next /runtime message (sent with the decision it
made, just before its waypoint; republished waypoints do not count) and the /runtime values.
Run by big-map-latency.sh, against a bridge started with sim:=false.
"""
import array
import sys
import threading
import time

import rospy
from nav_msgs.msg import OccupancyGrid, Odometry
from std_msgs.msg import Float32, String


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 4000
    rospy.init_node("big_map_probe", anonymous=True, disable_signals=True)
    got, statuses, rts = [], [], []
    ev = threading.Event()

    def on_runtime(m):
        rts.append(m.data)
        got.append(time.monotonic())
        ev.set()

    rospy.Subscriber("/cogniplan/status", String, lambda m: statuses.append(m.data), queue_size=100)
    rospy.Subscriber("/runtime", Float32, on_runtime, queue_size=100)
    map_pub = rospy.Publisher("/map", OccupancyGrid, queue_size=1, latch=True)
    odom_pub = rospy.Publisher("/state_estimation", Odometry, queue_size=1, latch=True)
    res = 0.05
    m = OccupancyGrid()
    m.header.frame_id = "map"
    m.info.width = m.info.height = n
    m.info.resolution = res
    m.info.origin.position.x = m.info.origin.position.y = -n * res / 2
    m.info.origin.orientation.w = 1.0
    cells = array.array("b", [-1]) * (n * n)
    c = n // 2
    hx, hy = min(600, c), min(400, c)  # 60 x 40 m, or the whole map when smaller
    for y in range(max(c - hy, 0), min(c + hy, n)):
        row = y * n
        cells[row + c - hx:row + c + hx] = array.array("b", [0]) * (2 * hx)
        for x0 in range(c - hx, c + hx, 160):
            x1 = min(x0 + 4, c + hx)
            if not c - 20 <= y < c + 20:  # a door in every wall
                cells[row + x0:row + x1] = array.array("b", [100]) * (x1 - x0)
    m.data = cells.tolist()
    time.sleep(2.0)
    map_pub.publish(m)
    lat = []
    for i in range(8):
        ev.clear()
        o = Odometry()
        o.header.frame_id = "map"
        o.header.stamp = rospy.Time.now()
        o.pose.pose.position.x, o.pose.pose.position.y = 1.0 + 0.2 * i, 1.0
        o.pose.pose.orientation.w = 1.0
        t = time.monotonic()
        odom_pub.publish(o)
        if ev.wait(60):
            lat.append(got[-1] - t)
        time.sleep(0.5)
    print("map %dx%d at %.2f m: odometry -> decision s: %s" % (n, n, res, " ".join("%.2f" % x for x in lat)))
    print("bridge /runtime ms: %s" % " ".join("%.0f" % x for x in rts[-8:]))
    print("last statuses: %s" % statuses[-3:])


if __name__ == "__main__":
    main()
