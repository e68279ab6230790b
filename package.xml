<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>flexarm_control</name>
  <version>0.1.0</version>
  <description>Decentralized joint control of flexible and coupled mechanisms: one controller
    node per joint (cascaded PID and more), plant simulators of three published rigs, a bag
    recorder and a tracking-error evaluator.</description>
  <maintainer email="flexarm@example.com">flexarm developers</maintainer>
  <license>Apache-2.0</license>

  <depend>flexarm_msgs</depend>

  <!-- the plants' C kernels (optional: kernels.py falls back to Python without them) -->
  <build_depend>python3-dev</build_depend>
  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>domain_coordinator</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <!-- dask, distributed (the cluster engine) and optuna (gain search) have no rosdep keys
       for Jazzy's platforms: pip install -r requirements-extra.txt (pinned). -->
  <exec_depend>control_msgs</exec_depend>

  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>
  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-hypothesis</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
