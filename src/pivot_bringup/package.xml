<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>pivot_bringup</name>
  <version>0.1.0</version>
  <description>Bringup of the pivot-grasp feeding cell: the cell's one parameter file, the cell
    description both launchers build from, launch files for the cell and each node, and the
    process launcher used where ros2 launch is not installed.</description>
  <maintainer email="maintainers@pivot-feeder.org">pivot_feeder_ws maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- the nodes the cell starts -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>pivot_msgs</exec_depend>
  <exec_depend>pivot_planner</exec_depend>
  <exec_depend>pivot_executor</exec_depend>
  <exec_depend>pivot_workcell_sim</exec_depend>
  <exec_depend>pose_sensor_sim</exec_depend>
  <!-- cell_description, cell_launcher -->
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- launch/*.launch.py -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>rclpy</test_depend>
  <test_depend>rcl_interfaces</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
