"""
What a run through the ROS nodes can be asked for: process layouts, modes, command paths.

Kept apart from :mod:`.ros_run` (which imports the plants, the plain loop and numpy, 0.3 s)
so the command line can offer them as choices before it imports anything heavy.
"""

#: Process layouts: one process per node, the controllers in one, everything in one.
LAYOUTS = ('isolated', 'controllers', 'shared')
#: Lockstep (the simulator waits for every command) or real time (a 1 kHz clock).
MODES = ('lockstep', 'realtime')
#: How the commands reach the simulator: stamped JointCommand, through the command mux,
#: or the unstamped ros2_control-style topics.
COMMAND_PATHS = ('direct', 'mux', 'float64_multi_array', 'float64')
