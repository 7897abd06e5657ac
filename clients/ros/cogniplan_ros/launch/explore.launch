<?xml version="1.0"?>
<!-- The simulated robot and the cogniplan bridge. The cogniplan server runs outside ROS
     (see clients/ros/README.md for the serve command).
     roslaunch cogniplan_ros explore.launch server:=http://127.0.0.1:8080 map_kind:=room seed:=1
     roslaunch cogniplan_ros explore.launch task:=navigate planner:=astar map_kind:=tunnel -->
<launch>
  <arg name="server" default="http://127.0.0.1:8080"/>
  <arg name="task" default="explore"/>
  <arg name="planner" default=""/>
  <arg name="map_kind" default="room"/>
  <arg name="seed" default="1"/>
  <arg name="max_steps" default="0"/>
  <arg name="rate" default="10.0"/>
  <arg name="n_predictions" default="0"/>
  <arg name="publish_graph" default="false"/>
  <arg name="pose_source" default="odom"/>
  <!-- metres; the server keeps paths through known space this far from walls (0: a point robot) -->
  <arg name="robot_radius" default="0.0"/>
  <arg name="run_id" default=""/>
  <arg name="sim" default="true"/>
  <arg name="rviz" default="false"/>
  <!-- see spec pitfall: a required node dying makes rostest report success; keep false in tests -->
  <arg name="required" default="false"/>

  <node if="$(arg sim)" name="sim_robot" pkg="cogniplan_ros" type="sim_robot_node.py" output="screen" required="$(arg required)">
    <param name="server" value="$(arg server)"/>
    <param name="task" value="$(arg task)"/>
    <param name="map_kind" value="$(arg map_kind)"/>
    <param name="seed" value="$(arg seed)"/>
    <param name="max_steps" value="$(arg max_steps)"/>
    <!-- type="str": roslaunch would read a run_id such as 0123 as the integer 123 -->
    <param name="run_id" type="str" value="$(arg run_id)"/>
  </node>

  <node name="cogniplan_bridge" pkg="cogniplan_ros" type="bridge_node.py" output="screen" required="$(arg required)">
    <param name="server" value="$(arg server)"/>
    <param name="task" value="$(arg task)"/>
    <param name="planner" value="$(arg planner)"/>
    <param name="rate" value="$(arg rate)"/>
    <param name="n_predictions" value="$(arg n_predictions)"/>
    <param name="publish_graph" value="$(arg publish_graph)"/>
    <param name="pose_source" value="$(arg pose_source)"/>
    <param name="robot_radius" value="$(arg robot_radius)"/>
    <param name="map_topic" value="/map"/>
    <param if="$(eval pose_source == 'odom')" name="pose_topic" value="/state_estimation"/>
    <param name="goal_topic" value="/goal"/>
    <!-- the simulator publishes map and pose with one stamp per step -->
    <param name="match_stamps" value="$(arg sim)"/>
  </node>

  <node if="$(arg rviz)" name="rviz" pkg="rviz" type="rviz" args="-d $(find cogniplan_ros)/rviz/cogniplan.rviz"/>
</launch>
