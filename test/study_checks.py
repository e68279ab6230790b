"""What a study's tests check of every study: registered, and the same through ROS as plain."""

import numpy as np
from numpy.testing import assert_allclose

from flexarm_control.evaluation.recording import count_messages
from flexarm_control.experiments import runner, study_module
from flexarm_control.experiments.ros_run import run_through_ros
from flexarm_control.experiments.runner import reference_trajectory, sample_count


def assert_registered(name, module, count, *examples):
    """Assert the study ``name`` is ``module``: ``count`` experiments, ``examples`` among them."""
    assert study_module(name) is module
    names = module.experiments()
    assert len(names) == count
    assert all(example in names for example in examples), examples


def ros_and_plain_runs(experiment, folder, domain_id):
    """
    Run ``experiment`` through ROS into ``folder`` and in the plain loop.

    Returns
    -------
    tuple
        ``(experiment, bag, plain)``: the experiment, the bag's path and the plain loop's
        Recording.

    """
    bag = run_through_ros(experiment, str(folder), domain_id=domain_id, timeout=300,
                          verbose=False)
    return experiment, bag, runner.run_plain_loop(experiment)


def samples_and_messages(experiment, bag, sample_time):
    """Return the run's sample count and the bag's message count per topic."""
    return (sample_count(experiment, reference_trajectory(experiment, sample_time),
                         sample_time), count_messages(bag))


def assert_ros_equals_plain(ros, plain, names):
    """Assert the bag's samples are the plain loop's: times, arrays ``names``, no command lost."""
    assert_allclose(ros.times, plain.times, rtol=0, atol=1e-12)
    for name in names:
        assert_allclose(getattr(ros, name), getattr(plain, name), rtol=0, atol=1e-9,
                        err_msg=name)
    assert not np.isnan(ros.command).any()
