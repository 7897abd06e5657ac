cmake_minimum_required(VERSION 3.0.2)
project(cogniplan_ros)
find_package(catkin REQUIRED)
catkin_package()
catkin_install_python(PROGRAMS scripts/bridge_node.py scripts/sim_robot_node.py
  DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(FILES scripts/cogniplan_http.py scripts/grid_wire.py DESTINATION ${CATKIN_PACKAGE_BIN_DESTINATION})
install(DIRECTORY launch rviz DESTINATION ${CATKIN_PACKAGE_SHARE_DESTINATION})
