r"""
node_container: several flexarm nodes in one process, sharing one executor.

The shared process layout (DESIGN section 4): the simulator, the joint controllers (still
one node per joint, as ros2_control's controller_manager hosts its controllers) and the
recorder exchange their messages without leaving the process's executor, which is several
times faster than one process per node (``docs/performance.md``); one process per node
keeps a crash from taking the others down. Each node reads its own section of the
parameter files by its name, exactly as it would alone::

    ros2 run flexarm_control node_container plant_simulator=plant_simulator \\
        joint1_controller=joint_controller joint2_controller=joint_controller \\
        --ros-args --params-file plant.yaml --params-file controllers.yaml

Each argument ``NAME=KIND`` adds a node named ``NAME`` of the executable ``KIND``
(:data:`NODE_KINDS`). The process exits once every node that can finish (the simulator at
the end of its run, the recorder once it holds every expected message) has, or on
SIGINT/SIGTERM.
"""

import argparse
import importlib
import sys

from rclpy.utilities import remove_ros_args

from flexarm_control.ros_interface.node_main import check_ros_arguments, run_nodes

# executable name -> (module, node class)
NODE_KINDS = {
    'plant_simulator': ('flexarm_plants.nodes.plant_simulator', 'PlantSimulatorNode'),
    'joint_controller': ('flexarm_control.nodes.joint_controller', 'JointControllerNode'),
    'trajectory_publisher': ('flexarm_control.nodes.trajectory_publisher',
                             'TrajectoryPublisherNode'),
    'bag_recorder': ('flexarm_control.nodes.bag_recorder', 'BagRecorderNode'),
    'command_mux': ('flexarm_control.nodes.command_mux', 'CommandMuxNode'),
}


def node_spec(text):
    """Parse ``NAME=KIND`` (argparse type)."""
    name, sep, kind = text.partition('=')
    if not sep or not name or kind not in NODE_KINDS:
        raise argparse.ArgumentTypeError(
            f'{text!r}: expected NAME=KIND with KIND one of {", ".join(NODE_KINDS)}')
    return name, kind


def _factory(name, kind):
    module, cls = NODE_KINDS[kind]
    node_cls = getattr(importlib.import_module(module), cls)
    return lambda: node_cls(node_name=name)


def main(args=None):
    """Run the nodes named on the command line in this process until they finish."""
    code = check_ros_arguments(sys.argv if args is None else args, 'node_container')
    if code:
        return code
    argv = remove_ros_args(sys.argv if args is None else args)[1:]
    parser = argparse.ArgumentParser(prog='node_container', description=__doc__.split('\n')[1])
    parser.add_argument('nodes', nargs='+', type=node_spec, metavar='NAME=KIND')
    specs = parser.parse_args(argv).nodes
    names = [name for name, _ in specs]
    if len(set(names)) != len(names):
        parser.error(f'node names must be unique (got {", ".join(names)})')
    return run_nodes([_factory(name, kind) for name, kind in specs], 'node_container',
                     args=args)


if __name__ == '__main__':
    sys.exit(main())
