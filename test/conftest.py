"""Shared test helpers: isolated ROS domains for node tests."""

import contextlib

import pytest

from flexarm_control.experiments.domains import reserved_domain_id

# The ids reserved during the current test, released when it ends: ROS 2's
# domain_coordinator has 100, and two suites side by side, each holding every id it ever
# used, ran out of them.
_reservations = contextlib.ExitStack()


def unique_domain_id():
    """
    Return a ROS_DOMAIN_ID (1..100) reserved for this test until it ends.

    Node tests use their own domain so parallel or leftover processes cannot cross-talk;
    the reservation (ROS 2's domain_coordinator) keeps a second suite running beside this
    one off it. Every process a test starts has ended by then (fixtures that start them
    are torn down first; module fixtures run their experiments to completion at set-up).
    """
    return _reservations.enter_context(reserved_domain_id())


@pytest.fixture
def context():
    """Yield an rclpy context of its own, on a reserved domain, shut down at the end."""
    import rclpy
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx, domain_id=unique_domain_id())
    yield ctx
    rclpy.try_shutdown(context=ctx)


@pytest.fixture(autouse=True)
def _release_domain_ids():
    yield
    _reservations.close()


# Modules whose results cannot depend on numpy's SIMD kernels: style checks, and ROS
# plumbing that compares a run with another of the same process tree (lockstep = plain
# loop, replay = recording, messages, signals, shutdown). `.ci/run` repeats every other
# module (marker ``numerics``) with numpy's dispatch lowered, so a number that holds only on
# one CPU fails in CI, not on a user's machine.
PLUMBING = frozenset({
    'test_flake8', 'test_pep257', 'test_nodes', 'test_shutdown', 'test_integration',
    'test_ros2_cli', 'test_command_mux', 'test_goal_semantics', 'test_message_kinds',
    'test_unclosed_bags', 'test_wire_format', 'test_cdr_decode', 'test_ros_lockstep',
    'test_replay', 'test_evaluation_imports', 'test_layers', 'test_user_errors',
    'test_bad_input_properties', 'test_repeated_names_and_dead_peers', 'test_run_outputs',
    'test_trajectory_action', 'test_cluster', 'test_fleet_evaluation', 'test_run_end',
    'test_spin_loop'})


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.module.__name__.rsplit('.', 1)[-1] not in PLUMBING:
            item.add_marker(pytest.mark.numerics)
