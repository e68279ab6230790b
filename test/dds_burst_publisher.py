"""
A node process for ``test_dds_profile``: once a subscriber matches, publish a paced burst.

Run as ``python test/dds_burst_publisher.py COUNT [lockstep|realtime]`` under flexarm's
``run_node`` (so with whatever Fast DDS profile ``run_node`` applies). It publishes COUNT
reliable Float64 samples on ``/dds_burst`` with that data QoS and pace (default lockstep:
keep all, 0.5 ms apart, a 2 kHz lockstep loop's pace; realtime: keep the last one, 1 ms
apart, a 1 kHz real-time loop's), and prints how
often the process's Fast DDS event thread (``dds.ev.*``) was woken meanwhile, or -1 where
no such thread exists (another middleware, or a Fast DDS that names its threads
otherwise).
"""

import os
import sys
import time

from rclpy.node import Node
from std_msgs.msg import Float64

from flexarm_control.ros_interface import qos
from flexarm_control.ros_interface.node_main import run_node


def event_thread_switches(pid='self'):
    """Return the voluntary context switches of a process's dds.ev threads, or -1."""
    total, found = 0, False
    for tid in os.listdir(f'/proc/{pid}/task'):
        try:
            with open(f'/proc/{pid}/task/{tid}/comm') as f:
                if not f.read().startswith('dds.ev.'):
                    continue
            with open(f'/proc/{pid}/task/{tid}/status') as f:
                status = f.read()
        except FileNotFoundError:
            continue
        found = True
        total += int(status.split('voluntary_ctxt_switches:')[1].split()[0])
    return total if found else -1


class BurstPublisher(Node):
    """Publish the burst once a subscriber matches; then finish."""

    def __init__(self, count, profile='lockstep'):
        super().__init__('dds_burst_publisher')
        self.count = count
        self.period = 0.0005 if profile == 'lockstep' else 0.001
        self.done = False
        self.pub = self.create_publisher(Float64, '/dds_burst', qos.data(profile))
        self.create_timer(0.01, self._burst)

    def _burst(self):
        if self.done or self.pub.get_subscription_count() == 0:
            return
        time.sleep(0.2)  # let discovery finish before counting
        before = event_thread_switches()
        for k in range(self.count):
            self.pub.publish(Float64(data=float(k)))
            time.sleep(self.period)
        after = event_thread_switches()
        print(f'event thread wake-ups: {after - before if before >= 0 else -1}', flush=True)
        self.done = True

    def finished(self):
        """Whether the burst has gone out."""
        return self.done


if __name__ == '__main__':
    count = int(sys.argv[1])
    profile = sys.argv[2] if len(sys.argv) > 2 else 'lockstep'
    sys.exit(run_node(lambda: BurstPublisher(count, profile), 'dds_burst_publisher',
                      sys.argv[:1]))
