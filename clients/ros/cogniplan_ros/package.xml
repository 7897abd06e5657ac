<?xml version="1.0"?>
<package format="2">
  <name>cogniplan_ros</name>
  <version>0.1.0</version>
  <description>ROS 1 (rospy) bridge to the cogniplan planning service, and a 2-D simulated robot
    backed by the server's simulator.</description>
  <maintainer email="cogniplan@example.com">cogniplan</maintainer>
  <license>MIT</license>
  <buildtool_depend>catkin</buildtool_depend>
  <exec_depend>rospy</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_ros</exec_depend>
  <exec_depend>python3-requests</exec_depend>
  <test_depend>rostest</test_depend>
  <test_depend>python3-pytest</test_depend>
</package>
