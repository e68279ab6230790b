"""
Runs of experiments as cluster tasks: one experiment, one task.

:func:`run_many` is how every study, sweep and tuning search executes its runs: each run
is a task on a Dask cluster (:mod:`flexarm_control.cluster`), a plain-loop run in the
worker process itself, a ROS run in the node processes the task starts on the worker's
machine. The task functions (:func:`plain_run`, :func:`ros_run`) get everything as
arguments (the experiment is pickled with its reference) and return the recording and its
evaluation to the client.
"""

import os

from flexarm_control.cluster import run_tasks

__all__ = ['run_many', 'plain_run', 'ros_run', 'DISCOVERY_ENV']

#: Node processes of a task discover only their own machine's: tasks on two machines of
#: one LAN, on the same ROS_DOMAIN_ID, never see each other.
DISCOVERY_ENV = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def plain_run(experiment, evaluate=None, options=None, keep_recording=True):
    """
    Run ``experiment`` in the plain loop; return ``(recording, evaluation)``.

    ``options``: keyword arguments of
    :func:`~flexarm_control.experiments.runner.run_plain_loop`. ``keep_recording=False``
    returns None for the recording (only the evaluation travels back to the client).
    """
    from flexarm_control.experiments.runner import run_plain_loop
    recording = run_plain_loop(experiment, **(options or {}))
    evaluation = evaluate(experiment, recording) if evaluate else None
    return (recording if keep_recording else None), evaluation


def ros_run(experiment, output_dir, evaluate=None, options=None, keep_recording=True):
    """
    Run ``experiment`` through the ROS nodes; return ``(recording, evaluation)``.

    The task reserves a ROS_DOMAIN_ID on the worker's machine (ROS 2's domain_coordinator)
    for its lifetime only, and its nodes discover only this machine (:data:`DISCOVERY_ENV`).
    The bag goes to ``output_dir/<experiment>`` on the worker's machine (the client's too
    where it is shared storage). ``options``: keyword arguments of
    :func:`~flexarm_control.experiments.ros_run.run_through_ros`.
    """
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments.domains import reserved_domain_id
    from flexarm_control.experiments.ros_run import run_through_ros
    options = dict(options or {})
    extra_env = {**DISCOVERY_ENV, **options.pop('extra_env', {})}
    with reserved_domain_id() as domain_id:
        bag = run_through_ros(experiment, os.path.join(output_dir, experiment.name),
                              domain_id=domain_id, verbose=False, extra_env=extra_env,
                              **options)
    recording = read_recording(bag)
    evaluation = evaluate(experiment, recording) if evaluate else None
    return (recording if keep_recording else None), evaluation


def run_many(experiments, on_result, through_ros=True, output_dir=None, cluster='local',
             progress=True, storage='mcap', timeout=900.0, evaluate=None,
             controller_state=False, layout='shared', plain_options=None, ros_options=None,
             raise_failures=True, label='runs', keep_recording=True):
    """
    Run experiments as tasks on a Dask cluster; hand each result to ``on_result``.

    Parameters
    ----------
    experiments : sequence of Experiment
        What to run, one task each.
    on_result : callable(experiment, recording, evaluation)
        Called in the calling thread as each run completes (in completion order).
    through_ros : bool
        Lockstep ROS runs (:func:`ros_run`) or the plain loop (:func:`plain_run`).
    output_dir : str
        Parent folder of the ROS runs' bags and logs.
    cluster : str or distributed.Client
        ``local``, ``local:N``, ``tcp://HOST:PORT`` or an open Client.
    progress : bool or callable(str) or None
        The progress bar (True), one line per finished run (a callable), or nothing.
    storage, timeout, controller_state, layout
        Of the ROS runs (:func:`~flexarm_control.experiments.ros_run.run_through_ros`).
    evaluate : callable(experiment, recording), optional
        Evaluated in the worker.
    plain_options : dict or callable(experiment) -> dict, optional
        Keyword arguments of the plain loop, e.g. ``{'command_delay_samples': 1}`` (a
        callable gives each run its own, e.g. a sweep's delay).
    ros_options : dict, optional
        Further keyword arguments of the ROS runs, e.g. ``{'command_path': 'mux'}``.
    raise_failures : bool
        After every run has ended, raise
        :class:`~flexarm_control.cluster.RunFailures` if any failed (else return them).
    label : str
        The progress bar's label.
    keep_recording : bool
        Send each run's recording back (False: ``on_result`` gets None for it; a sweep
        that needs only the evaluation moves a few numbers instead of the samples).

    Returns
    -------
    list of RunFailure
        The runs that failed (empty when all completed).

    """
    experiments = list(experiments)
    if through_ros:
        if output_dir is None:
            raise ValueError('ROS runs need an output_dir')
        options = dict(storage=storage, timeout=timeout, controller_state=controller_state,
                       layout=layout, **(ros_options or {}))
        folder = os.path.abspath(output_dir)
        tasks = [(e.name, ros_run, (e, folder, evaluate, options, keep_recording))
                 for e in experiments]
    else:
        per_run = plain_options if callable(plain_options) else (lambda e: plain_options)
        tasks = [(e.name, plain_run, (e, evaluate, per_run(e), keep_recording))
                 for e in experiments]

    def deliver(index, result):
        recording, evaluation = result
        on_result(experiments[index], recording, evaluation)
    return run_tasks(tasks, deliver, cluster=cluster, progress=progress,
                     raise_failures=raise_failures, label=label)
