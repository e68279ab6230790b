"""
Publishing that a slow or vanished subscriber cannot turn into a crash.

``Publisher.publish`` raises when the middleware refuses a sample: a KEEP_ALL history full
of samples a slow reader has not acknowledged (``Failed to publish: cannot publish data``
after the writer's blocking time), or a context already shut down by a signal. A
:class:`GuardedPublisher` counts and reports such a failure instead. With ``lossless``
(the lockstep profile) it retries until the sample is accepted, so the slow reader slows
the run instead of losing a sample (by design: lockstep is lossless); otherwise (real time)
the sample is dropped and the next one goes out on time. A stop request (SIGINT/SIGTERM)
ends the retrying.

With ``wait_for_subscribers`` it is also the writer's half of a start-up handshake.
Discovery matches each side of a pair on its own: a reader that has matched a writer (what
``get_publisher_count`` on the reader's node shows) can still be unknown to the writer,
and a sample the writer sends then never reaches it (VOLATILE). Only the writer's node
sees its own matches, so until the publisher has matched that many subscriptions its
samples are held, every one with ``lossless``, else the newest only (a real-time reader
wants the latest command, not a backlog), and sent in order once they have matched.
"""

from rclpy.clock import Clock, ClockType
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from flexarm_control.ros_interface.node_main import stop_requested

# What publish raises: the middleware refused the sample, or the publisher or its context
# is gone (shutdown under way).
PUBLISH_ERRORS = (_rclpy.RCLError, _rclpy.InvalidHandle, RuntimeError)
GATE_POLL = 0.005  # [s] how often held samples look for their subscribers


class GuardedPublisher:
    """
    Wrap an rclpy publisher: failed publishes are counted and logged, never raised.

    Parameters
    ----------
    node : rclpy.node.Node
        Owner (its logger and context).
    publisher : rclpy.publisher.Publisher
        The publisher to guard.
    lossless : bool
        Retry a refused sample until it is accepted (or the context shuts down).
    wait_for_subscribers : int
        Hold samples until the publisher has matched this many subscriptions (0: never
        hold).

    """

    def __init__(self, node, publisher, lossless=False, wait_for_subscribers=0):
        self._node = node
        self.publisher = publisher
        self.lossless = lossless
        self.failures = 0
        self.topic_name = publisher.topic_name
        self.wait_for_subscribers = int(wait_for_subscribers)
        self.held = 0  # samples that waited for the subscribers, in all
        self._held = None  # the samples waiting now; None once the subscribers are there
        self._gate_timer = None
        if self.wait_for_subscribers > 0:
            self._held = []
            # Steady clock: with use_sim_time there is no /clock before the run starts.
            self._gate_timer = node.create_timer(
                GATE_POLL, self._gate_is_open, clock=Clock(clock_type=ClockType.STEADY_TIME))

    @property
    def holding(self):
        """Return how many samples wait for the subscribers now."""
        return len(self._held) if self._held is not None else 0

    def publish(self, msg):
        """Publish ``msg`` (or hold it, see ``wait_for_subscribers``); False if refused."""
        if self._held is not None and not self._gate_is_open():
            if not self.lossless:
                self._held.clear()
            self._held.append(msg)
            self.held += 1
            self._node.get_logger().info(
                f'{self.topic_name}: holding samples until {self.wait_for_subscribers} '
                f'subscriptions have matched ({self.get_subscription_count()} so far)',
                throttle_duration_sec=5.0)
            return True
        return self._publish(msg)

    def _gate_is_open(self):
        if self._held is None:
            return True
        if self.get_subscription_count() < self.wait_for_subscribers:
            return False
        held, self._held = self._held, None
        self._gate_timer.cancel()  # (destroyed with the publisher: this may be its callback)
        if held:
            self._node.get_logger().info(
                f'{self.topic_name}: {self.wait_for_subscribers} subscriptions matched; '
                f'sending the {len(held)} held sample(s)')
        for msg in held:
            self._publish(msg)
        return True

    def destroy_gate(self):
        """Stop looking for subscribers (the publisher goes; held samples are dropped)."""
        if self._gate_timer is not None:
            self._node.destroy_timer(self._gate_timer)
            self._gate_timer = None

    def _publish(self, msg):
        while True:
            try:
                self.publisher.publish(msg)
                return True
            except PUBLISH_ERRORS as exc:
                self.failures += 1
                if not self._node.context.ok() or stop_requested():
                    return False
                self._node.get_logger().warning(
                    f'{self.topic_name}: publish failed ({exc}); {self.failures} so far'
                    + ('; retrying (lossless)' if self.lossless else '; sample dropped'),
                    throttle_duration_sec=2.0)
                if not self.lossless:
                    return False

    def get_subscription_count(self):
        """Return the matched subscriptions (0 once the publisher is gone)."""
        try:
            return self.publisher.get_subscription_count()
        except PUBLISH_ERRORS:
            return 0

    def wait_for_all_acked(self, timeout):
        """Wait for every reliable subscriber to acknowledge (see rclpy's Publisher)."""
        try:
            return self.publisher.wait_for_all_acked(timeout)
        except PUBLISH_ERRORS:
            return False
