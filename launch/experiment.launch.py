"""
Any flexarm experiment, the way ``flexarm run`` runs it: simulator, one controller node per
joint, reference publisher and (by default) the bag recorder; ends when the run ends.

Usage (a real ROS 2 install, or the ros2 CLI of ``../shared/ros2-tools``)::

    ros2 launch flexarm_control experiment.launch.py experiment:=flywheel-pid-circle-coupled
    ros2 launch flexarm_control experiment.launch.py experiment:=cmm-rigid-ptc-37.5 \\
        layout:=shared output:=/tmp/corner mode:=lockstep record:=true

``flexarm list`` prints the experiment names. The node parameter files, the reference CSV,
the bag (``<output>/bag``) and the simulator's applied-command log are written by the same
code as ``flexarm run`` (``flexarm_control.experiments.ros_run.plan_run``), so the launch
gives the same samples; score the bag with ``flexarm evaluate <output>/bag``. The launch
shuts down by itself once the recorder holds every sample (lockstep) or the simulation has
ended (real time, or ``record:=false``).

Arguments: ``experiment``, ``output`` (default ``results/<experiment>-<YYYYmmdd-HHMMSS>``,
so the same launch twice gives two bags; a named one that exists is refused unless
``overwrite:=true``), ``overwrite``, ``layout``
(``isolated``: one process per node; ``controllers``: the controllers share one;
``shared``: all in one), ``mode`` (``lockstep``/``realtime``), ``delay`` (computation delay
in samples), ``command_path`` (``direct`` or ``mux``: through command_mux as a ros2_control
group effort controller would take it), ``record`` (``true``/``false``), ``storage``
(``mcap``/``sqlite3``), ``stop_after`` (simulated seconds: the first part of the
experiment only, as ``flexarm run --stop-after``).
"""

import dataclasses
import os
import signal

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument, EmitEvent, OpaqueFunction, RegisterEventHandler)
from launch.event_handlers import OnProcessExit
from launch.events import Shutdown
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from flexarm_control.experiments import get_experiment
from flexarm_control.experiments.output_folder import output_folder, OutputFolderError
from flexarm_control.experiments.ros_run import (
    process_commands, plan_run, RECORDER, RunError, SIMULATOR_NODE)

ARGUMENTS = (
    ('experiment', 'flywheel-pid-circle-coupled', 'experiment name (flexarm list)'),
    ('output', '', 'output folder (default results/<experiment>-<time stamp>)'),
    ('overwrite', 'false', 'write into a named output folder that exists (its bag replaced)'),
    ('layout', 'isolated', 'isolated, controllers or shared'),
    ('mode', 'lockstep', 'lockstep or realtime'),
    ('delay', '0', 'command_delay_samples'),
    ('command_path', 'direct', 'direct (JointCommand) or mux (Float64MultiArray)'),
    ('record', 'true', 'record a bag'),
    ('storage', 'mcap', 'mcap or sqlite3'),
    ('stop_after', '', 'end after this many simulated seconds (empty: the whole experiment)'),
)


def _actions(context):
    arg = {name: LaunchConfiguration(name).perform(context) for name, _, _ in ARGUMENTS}
    experiment = get_experiment(arg['experiment'])
    if arg['stop_after']:
        experiment = dataclasses.replace(experiment, stop_after=float(arg['stop_after']))
    record = arg['record'].lower() in ('1', 'true', 'yes')
    overwrite = arg['overwrite'].lower() in ('1', 'true', 'yes')
    try:
        output = output_folder(arg['output'], experiment.name, knob='output:=',
                               overwrite_knob='overwrite:=true', overwrite=overwrite)
        plan = plan_run(experiment, os.path.abspath(output), storage=arg['storage'],
                        mode=arg['mode'], command_delay_samples=int(arg['delay']),
                        command_path=arg['command_path'], record=record,
                        overwrite=overwrite)
    except (OutputFolderError, RunError) as exc:
        # launch prints it in one line ("Caught exception in launch ...: <this>")
        raise RuntimeError(str(exc)) from None
    print(f'[experiment.launch.py] output in {output}', flush=True)
    actions = []
    ends = None
    for process, group, argv in process_commands(plan, arg['layout']):
        params = argv[argv.index('--ros-args') + 1:]
        files = [params[i + 1] for i, a in enumerate(params) if a == '--params-file']
        kinds = [plan.nodes[name][0] for name in group]
        if len(group) == 1:
            node = Node(package='flexarm_control', executable=kinds[0], name=group[0],
                        parameters=files, output='screen')
        else:
            node = Node(package='flexarm_control', executable='node_container',
                        arguments=[f'{n}={k}' for n, k in zip(group, kinds)],
                        parameters=files, output='screen')
        actions.append(node)
        # The run is over when the recorder has everything (it exits then), or, without
        # one, when the simulator has ended.
        if (RECORDER if record else SIMULATOR_NODE) in group:
            ends = node
    actions.append(RegisterEventHandler(OnProcessExit(target_action=ends, on_exit=_run_over)))
    return actions


def _run_over(event, context):
    """
    End the launch once the node that ends the run has exited; fail if it failed.

    A recorder killed mid-run leaves an incomplete bag: the launch then exits 1 naming
    it (launch prints "Caught exception in launch ...: <this>"), not 0 as if complete.
    """
    if event.returncode != 0:
        how = (f'killed by {signal.Signals(-event.returncode).name}'
               if event.returncode < 0 and -event.returncode in signal.valid_signals()
               else f'exit code {event.returncode}')
        raise RuntimeError(f'{event.action.name} ended before the run did ({how}); '
                           f'the run failed (its bag, if any, is incomplete)')
    return [EmitEvent(event=Shutdown(reason='run complete'))]


def generate_launch_description():
    return LaunchDescription(
        [DeclareLaunchArgument(name, default_value=default, description=text)
         for name, default, text in ARGUMENTS] + [OpaqueFunction(function=_actions)])
