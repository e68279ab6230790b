"""
The ``flexarm`` command: run experiments through ROS 2 and evaluate bags.

Does not need the ``ros2`` CLI. ``flexarm run EXPERIMENT`` starts the simulator, one
controller process per joint, the trajectory publisher and the recorder, waits for the end,
stops everything, evaluates the bag and prints the metrics; ``flexarm study STUDY`` does
that for every experiment of a study and writes its tables and figures; ``flexarm evaluate
BAG`` runs the evaluator alone; ``flexarm design`` runs the controller design procedures.
"""

import argparse
import dataclasses
import math
import os
import sys
import time


def _cluster_argument(parser):
    parser.add_argument('--cluster', default='local', metavar='local[:N]|tcp://HOST:PORT',
                        help='where the runs execute: an embedded Dask cluster of N worker '
                        'processes (default: one per core, on 127.0.0.1) or a running dask '
                        'scheduler (docs/cluster.md)')


def _experiment_names():
    from flexarm_control.experiments import all_experiments
    return sorted(all_experiments())


def _print_result(result, title, output):
    """Print a study's result: an EvaluationResult table or a flat metrics mapping."""
    from flexarm_control.evaluation.metrics import EvaluationResult
    from flexarm_control.evaluation.report import format_table
    if isinstance(result, EvaluationResult):
        print(format_table(result, title=title))
        print(f'tables and plots in {output}')
        return
    print(title)
    for key, value in result.items():
        print(f'  {key}: {value}')


def _save_result(result, path):
    import json
    from flexarm_control.evaluation.metrics import EvaluationResult
    from flexarm_control.evaluation.report import write_json
    if isinstance(result, EvaluationResult):
        write_json(result, path)
    else:
        from flexarm_control.provenance import provenance
        with open(path, 'w') as f:
            json.dump({**result, 'provenance': provenance()}, f, indent=2, default=float)
    print(f'metrics written to {path}')


def realtime_report(summary, priority=0):
    """
    Return the line ``flexarm run --mode realtime`` prints about the run's timing.

    It says how real time was held and, when wake-ups were late, where their time went
    and what helps: the stepping thread waiting for a CPU (other threads held it:
    SCHED_FIFO, ``--priority``) or the hypervisor's steal (nothing inside the VM).

    Parameters
    ----------
    summary : dict
        :func:`~flexarm_control.experiments.ros_run.simulator_summary` of the run.
    priority : int
        The ``--priority`` it ran with (0: the default scheduler).

    """
    factor, late = summary.get('realtime_factor'), summary.get('late_wakeups')
    if factor is None or late is None:
        return 'real time: the simulator logged no timing summary'
    samples = max(summary.get('samples', 0), 1)
    text = (f'real time: factor {factor:.4f}, {late} late wake-ups '
            f'({100 * late / samples:.2f} % of {samples} samples)')
    wait, steal = summary.get('cpu_wait_ms'), summary.get('steal_ms')
    if wait is not None:
        text += f'; the stepping thread waited {wait:.0f} ms for a CPU'
    if steal is not None:
        text += f'; hypervisor steal {steal:.0f} ms'
    if late and wait is not None and wait > (steal or 0) and not priority:
        text += ' (other threads held the CPU: --priority 49 runs the nodes under SCHED_FIFO)'
    elif late and steal is not None and steal >= (wait or 0):
        text += ' (the VM\'s host ran another guest: nothing inside this machine helps)'
    return text


def _one_line(exc):
    """Return an error as the text a user reads (a path error says what is wrong)."""
    from flexarm_control.user_errors import describe_os_error
    return describe_os_error(exc) if isinstance(exc, OSError) else str(exc)


def _prepare_outputs(folder, files=()):
    """
    Create the output ``folder`` and check the output ``files`` can be written, before work.

    ``files``: ``(option, path)`` pairs (a None path is skipped).

    Returns 0, or 2 after a one-line error (a regular file where the folder goes, a file on
    the way, no permission, a missing folder for a file).
    """
    from flexarm_control.user_errors import (
        check_output_file, make_output_folder, UsageError)
    try:
        if folder is not None:
            make_output_folder(folder)
        for option, path in files:
            if path:
                check_output_file(path, option)
    except UsageError as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return 2
    return 0


def cmd_run(args):
    from flexarm_control.evaluation.errors import BagError
    from flexarm_control.evaluation.recording import read_recording
    from flexarm_control.experiments import get_experiment, study_module
    from flexarm_control.experiments.ros_run import run_through_ros, RunError
    from flexarm_control.experiments.runner import run_plain_loop
    try:
        experiment = get_experiment(args.experiment)
    except ValueError as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return 2
    if args.stop_after is not None:
        experiment = dataclasses.replace(experiment, stop_after=args.stop_after)
    study = study_module(experiment.study)
    output = _output_folder(args, experiment.name)
    if output is None:
        return 2
    code = _prepare_outputs(None, [('--json', args.json)])
    if code:
        return code
    t0 = time.monotonic()
    try:
        if args.plain:
            print(f'{experiment.name}: plain-Python loop (no ROS), command delay '
                  f'{args.delay} samples')
            recording = run_plain_loop(experiment, command_delay_samples=args.delay)
        else:
            via = '' if args.command_path == 'direct' else f', commands via {args.command_path}'
            print(f'{experiment.name}: simulator + one controller node per joint + '
                  f'recorder ({args.mode}, layout {args.layout}, command delay '
                  f'{args.delay} samples{via}); output in {output}')
            bag = run_through_ros(experiment, output, storage=args.storage,
                                  domain_id=args.domain_id, timeout=args.timeout,
                                  mode=args.mode, layout=args.layout,
                                  command_delay_samples=args.delay,
                                  command_path=args.command_path,
                                  overwrite=args.overwrite,
                                  process_priority=args.priority,
                                  realtime_options={'realtime_priority': args.priority + 1}
                                  if args.priority else None,
                                  node_parameters=_simulator_parameters(args))
            print(f'bag: {bag}')
            if args.mode == 'realtime':
                from flexarm_control.experiments.ros_run import simulator_summary
                print(realtime_report(simulator_summary(output), args.priority))
            recording = read_recording(bag)
        result = study.evaluate(experiment, recording)
    except (RunError, BagError, ValueError, OSError) as exc:
        print(f'flexarm: {_one_line(exc)}', file=sys.stderr)
        return 1
    print(f'{recording.samples} samples in {time.monotonic() - t0:.1f} s wall')
    write_reports = getattr(study, 'write_reports', None)
    if write_reports is not None:
        write_reports(experiment, result, recording, output)
    _print_result(result, experiment.name, output)
    if args.json:
        _save_result(result, args.json)
    return 0


def cmd_study(args):
    from flexarm_control.cluster.engine import prepare_workers
    from flexarm_control.experiments import study_module, worker_modules
    names = list(dict.fromkeys(args.study))  # a study named twice runs once
    output = _output_folder(args, f'study-{"-".join(names)}')
    if output is None:
        return 2  # before the fork server: it would hold a pipe reader's end until imported
    # Then the workers' fork server imports while this process imports and starts the
    # scheduler (started 0.13 s sooner than after the study modules' imports).
    prepare_workers(args.cluster, worker_modules(names))
    from flexarm_control.experiments.ros_run import RunError
    from flexarm_control.experiments.study import run_studies, run_study
    failed = []

    def summary(name, result, seconds, folder):
        failed.extend(result.failures)
        for failure in result.failures:
            print(f'flexarm: run failed: {failure}', file=sys.stderr)
        print(f'study {name}: {len(result.rows)} runs ({len(result.resumed)} resumed, '
              f'{len(result.failures)} failed) in {seconds:.1f} s wall; results in {folder}')
    t0 = time.monotonic()
    options = dict(through_ros=not args.plain, cluster=args.cluster,
                   progress=_progress(args), layout=args.layout, resume=args.resume,
                   ros_options={'node_parameters': _simulator_parameters(args)})
    try:
        if len(names) == 1:
            summary(names[0], run_study(study_module(names[0]), output, **options),
                    time.monotonic() - t0, output)
        else:
            # One cluster for all: its start and the workers' imports are paid once.
            run_studies(names, output, on_study=lambda name, result, seconds: summary(
                name, result, seconds, os.path.join(output, name)), **options)
            print(f'{len(names)} studies in {time.monotonic() - t0:.1f} s wall; results in '
                  f'{output}')
    except (RunError, ValueError, OSError) as exc:
        print(f'flexarm: {_one_line(exc)}', file=sys.stderr)
        return 1
    return 1 if failed else 0


def _simulator_parameters(args):
    """Return ``node_parameters`` of the ROS runs from ``--command-timeout`` (or None)."""
    from flexarm_control.experiments.runner import SIMULATOR_NODE
    if args.command_timeout is None:
        return None
    return {SIMULATOR_NODE: {'command_timeout': args.command_timeout}}


def _output_folder(args, stem):
    """Return the output folder (None after a one-line error); check ``--cluster`` too."""
    from flexarm_control.cluster import ClusterError, parse_cluster
    from flexarm_control.experiments.output_folder import output_folder, OutputFolderError
    try:
        if getattr(args, 'cluster', None) is not None:
            parse_cluster(args.cluster)
        return output_folder(args.output, stem, overwrite=args.overwrite,
                             resume=getattr(args, 'resume', False))
    except (OutputFolderError, ClusterError) as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return None


def cmd_sweep(args):
    from flexarm_control.experiments import sensitivity
    output = _output_folder(args, f'sweep-{args.sweep}')
    if output is None:
        return 2
    t0 = time.monotonic()
    result = sensitivity.run_sweep(output, cluster=args.cluster, progress=_progress(args),
                                   resume=args.resume)
    for failure in result['failures']:
        print(f'flexarm: run failed: {failure}', file=sys.stderr)
    print('\n'.join(sensitivity.markdown(result['summary'], len(result['rows']))))
    print(f'sweep {args.sweep}: {len(result["rows"])} runs ({len(result["resumed"])} resumed, '
          f'{len(result["failures"])} failed) in {time.monotonic() - t0:.1f} s wall; '
          f'results in {output}')
    return 1 if result['failures'] else 0


def _progress(args):
    # The bar on a terminal; one line per run in a log (CI, a batch job).
    return True if sys.stderr.isatty() and not getattr(args, 'quiet', False) else print


def cmd_tune_arm6(args):
    from flexarm_control.experiments import arm6_tuning
    t0 = time.monotonic()
    laws = args.laws or list(arm6_tuning.LAWS)
    designs = arm6_tuning.design()
    for d in designs:
        print(f'{d.joint}: J {d.inertia:.4g} kg m^2, scale {d.scale:.4g}, poles '
              f'{", ".join(f"{p:.4g}" for p in d.poles)} rad/s, T {d.torque_need:.4g} N m, '
              f'Delta1 {d.torque_rate:.4g} N m/s')
    if args.dry_run:
        print('(dry run: config/ unchanged)')
    else:
        for path in arm6_tuning.write_configs(laws):
            print(f'  wrote {path}')
    print(f'tuning: {time.monotonic() - t0:.1f} s wall')
    return 0


def cmd_tune(args):
    if args.study == 'arm6':
        if args.pd_scale != 1.0 or args.output:
            print('flexarm: --pd-scale and --output are options of tune flywheel',
                  file=sys.stderr)
            return 2
        return cmd_tune_arm6(args)
    if args.search == 'optuna':
        return cmd_tune_optuna(args)
    from flexarm_control.experiments import flywheel_tuning
    t0 = time.monotonic()
    if args.pd_scale != 1.0 and not args.dry_run:
        print('flexarm: --pd-scale is a sensitivity study; use it with --dry-run',
              file=sys.stderr)
        return 2
    output = _output_folder(args, 'tuning-flywheel')
    if output is None:
        return 2
    flywheel_tuning.PD_SCALE = args.pd_scale
    try:
        flywheel_tuning.tune(args.laws or None, output_dir=output, write=not args.dry_run,
                             cluster=args.cluster)
    except ValueError as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return 1
    print(f'tuning: {time.monotonic() - t0:.1f} s wall; sweep tables in '
          f'{os.path.join(output, "tuning.md")}')
    return 0


def cmd_tune_optuna(args):
    from flexarm_control.experiments import gain_search
    objectives = [o.strip() for o in args.objectives.split(',') if o.strip()]
    bad = [o for o in objectives if o not in gain_search.OBJECTIVES]
    if args.study != 'flywheel' or bad or not 1 <= len(objectives) <= 2 or not args.laws:
        print('flexarm: --search optuna: tune flywheel --laws LAW.. with --objectives one or '
              f'two of {",".join(gain_search.OBJECTIVES)}', file=sys.stderr)
        return 2
    output = _output_folder(args, 'gain-search')
    if output is None:
        return 2
    t0 = time.monotonic()
    from flexarm_control.cluster import open_client
    with open_client(args.cluster) as client:
        for law in args.laws:
            trials, committed = gain_search.search(
                law, args.trials, objectives, seed=args.seed, cluster=client,
                progress=print)
            paths = gain_search.write_front(law, trials, committed, objectives, output)
            front = [t for t in trials if t.on_front]
            print(f'{law}: {len(front)} Pareto points of {len(trials)} trials '
                  f'({sum(t.refused is not None for t in trials)} refused); '
                  f'{", ".join(paths)}')
            if args.apply is not None:
                try:
                    print(f'  wrote {gain_search.apply_front_point(law, trials, args.apply)}')
                except ValueError as exc:
                    print(f'flexarm: {exc}', file=sys.stderr)
                    return 1
    print(f'gain search: {time.monotonic() - t0:.1f} s wall; results in {output}')
    return 0


def cmd_trajectory(args):
    from flexarm_control.experiments import get_experiment
    from flexarm_control.experiments.runner import (
        reference_trajectory, resolved_parameters, SIMULATOR_NODE)
    from flexarm_control.trajectories.trajectory_file import write_trajectory_csv
    try:
        experiment = get_experiment(args.experiment)
    except ValueError as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return 2
    code = _prepare_outputs(None, [('--output', args.output)])
    if code:
        return code
    ts = float(resolved_parameters(experiment)[SIMULATOR_NODE]['sample_time'])
    trajectory = reference_trajectory(experiment, ts)
    write_trajectory_csv(trajectory, args.output)
    print(f'{experiment.name}: {len(trajectory.times)} points, {trajectory.duration:.3f} s '
          f'-> {args.output} (publish with trajectory_publisher trajectory_file:=...)')
    return 0


def cmd_play(args):
    import os as _os
    from flexarm_control.evaluation.errors import BagError
    from flexarm_control.evaluation.playback import open_playback, parse_remaps
    try:
        remaps = parse_remaps(args.remap)
        with open_playback(args.bag, args.topics, args.exclude, remaps, args.start_offset):
            pass  # a one-line error here, before ROS starts
    except (BagError, ValueError) as exc:
        print(f'flexarm: {exc}', file=sys.stderr)
        return 1
    if args.domain_id is not None:
        _os.environ['ROS_DOMAIN_ID'] = str(args.domain_id)
    from rclpy.parameter import Parameter
    from flexarm_control.nodes.bag_player import BagPlayerNode, NODE_NAME
    from flexarm_control.ros_interface.node_main import run_node
    overrides = [Parameter('bag_path', value=_os.fspath(args.bag)),
                 Parameter('rate', value=float(args.rate)),
                 Parameter('start_offset', value=float(args.start_offset)),
                 Parameter('loop', value=bool(args.loop)),
                 Parameter('publish_clock', value=bool(args.clock)),
                 Parameter('start_delay', value=float(args.start_delay))]
    for name, values in (('topics', args.topics), ('exclude_topics', args.exclude),
                         ('remap', args.remap)):
        if values:
            overrides.append(Parameter(name, value=list(values)))
    return run_node(lambda: BagPlayerNode(parameter_overrides=overrides), NODE_NAME,
                    errors=(BagError, ValueError, OSError), error_code=1)


def cmd_replay(args):
    from flexarm_control.evaluation.errors import BagError
    from flexarm_control.evaluation.law_replay import replay_command
    try:
        return replay_command(args)
    except (BagError, ValueError, OSError) as exc:
        print(f'flexarm: {_one_line(exc)}', file=sys.stderr)
        return 1


def _add_replay_commands(sub):
    play = sub.add_parser('play', help='play a bag into the ROS graph with its recorded '
                          'timing (the bag_player node; no ros2 bag needed)')
    play.add_argument('bag', help='bag directory or .mcap/.db3 file')
    play.add_argument('--topics', nargs='+', metavar='TOPIC', help='topics to play '
                      '(default: all)')
    play.add_argument('--exclude', nargs='+', metavar='TOPIC', default=(),
                      help='topics not to play')
    play.add_argument('--remap', nargs='+', metavar='FROM:=TO', default=(),
                      help='publish a bag topic under another name')
    play.add_argument('--rate', type=float, default=1.0,
                      help='rate factor (default 1; 0: as fast as possible)')
    play.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                      help='skip the first S seconds of the bag')
    play.add_argument('--loop', action='store_true', help='start over at the end')
    play.add_argument('--clock', action='store_true',
                      help='publish /clock from the bag time (for use_sim_time nodes)')
    play.add_argument('--start-delay', type=float, default=0.5, metavar='S',
                      help='wall seconds before the first message (discovery; default 0.5)')
    play.add_argument('--domain-id', type=int, default=None, help='ROS_DOMAIN_ID')
    play.set_defaults(func=cmd_play)
    replay = sub.add_parser(
        'replay', help='open loop: feed a bag\'s measurements to a law sample by sample and '
        'compare its commands with the recorded ones')
    replay.add_argument('bag', help='bag directory or .mcap/.db3 file')
    replay.add_argument('--joint', action='append', metavar='J', required=True,
                        help='joint to replay (repeat for several)')
    replay.add_argument('--controller', metavar='TYPE', default=None,
                        help='law to replay (default: the one the bag recorded)')
    replay.add_argument('--params', metavar='FILE', default=None,
                        help='ROS parameter file with the law\'s gains (default: the ones '
                        'the bag recorded)')
    replay.add_argument('--json', metavar='FILE', help='write the comparison as JSON')
    replay.add_argument('--plot', metavar='PNG', help='plot both commands (default '
                        'replay_<joint>.png beside --json, none without it)')
    replay.set_defaults(func=cmd_replay)


def build_parser():
    from flexarm_control.experiments import STUDIES
    from flexarm_control.experiments.ros_run_options import COMMAND_PATHS, LAYOUTS
    parser = argparse.ArgumentParser(
        prog='flexarm', description=__doc__.split('\n\n')[0],
        epilog='`flexarm list` prints the experiment names.')
    sub = parser.add_subparsers(dest='command', required=True)
    run = sub.add_parser('run', help='run an experiment through the ROS 2 nodes',
                         epilog='`flexarm list` prints the experiment names.')
    run.add_argument('experiment', help='experiment name (see the list below)')
    run.add_argument('--output', help='output folder (default results/<name>-<time>)')
    run.add_argument('--json', help='write the metrics as JSON to this file')
    run.add_argument('--overwrite', action='store_true',
                     help='write into a named --output that exists (its bag is replaced)')
    run.add_argument('--plain', action='store_true',
                     help='run the same classes in a plain Python loop, without ROS')
    run.add_argument('--storage', choices=['mcap', 'sqlite3'], default='mcap')
    run.add_argument('--domain-id', type=int, default=None,
                     help='ROS_DOMAIN_ID for the nodes (default: inherited)')
    run.add_argument('--timeout', type=float, default=900.0, help='wall-clock limit, s')
    run.add_argument('--layout', choices=LAYOUTS, default='isolated',
                     help='process layout: one process per node (isolated, default), the '
                     'controllers in one (controllers), or every node in one (shared, '
                     'fastest)')
    run.add_argument('--mode', choices=['lockstep', 'realtime'], default='lockstep',
                     help='simulator stepping: lockstep (deterministic) or on the wall clock')
    run.add_argument('--delay', type=int, default=0, metavar='SAMPLES',
                     help='computation delay: the command answering sample k acts from '
                     'k+SAMPLES (0: ideal lockstep; 1: a digital rig)')
    run.add_argument('--command-path', choices=COMMAND_PATHS, default='direct',
                     help='how the commands reach the simulator: direct (flexarm_msgs/'
                     'JointCommand, stamped), mux (through command_mux as one '
                     'Float64MultiArray, as to a ros2_control JointGroupEffortController), '
                     'float64_multi_array or float64 (per joint, unstamped, as to forward '
                     'command controllers)')
    run.add_argument('--priority', type=_fifo_priority, default=0, metavar='P',
                     help='start the node processes (all but a process of the recorder '
                     'alone) under SCHED_FIFO priority P (1..98, as chrt -f; the stepping '
                     'thread gets P+1), what real time needs in either layout; 0: default '
                     'scheduler')
    _command_timeout_argument(run)
    run.add_argument('--stop-after', type=_positive_seconds, metavar='SECONDS',
                     help='end after this many simulated seconds (a shorter check of the '
                     'same experiment; metrics then cover that part only)')
    run.set_defaults(func=cmd_run)
    study = sub.add_parser('study', help='run a whole study (every experiment) and write '
                           'its tables and figures; several studies share one cluster')
    study.add_argument('study', nargs='+', choices=list(STUDIES), metavar='STUDY',
                       help=f'{", ".join(STUDIES)}; with several, each writes into '
                       '--output/<study>')
    study.add_argument('--output', help='output folder (default results/study-<names>-<time>)')
    study.add_argument('--overwrite', action='store_true',
                       help='write into a named --output that exists (its runs are replaced)')
    study.add_argument('--plain', action='store_true',
                       help='run the same classes in a plain Python loop, without ROS')
    study.add_argument('--resume', action='store_true',
                       help='continue an interrupted study in its --output: runs whose '
                       'results exist are not run again')
    study.add_argument('--layout', choices=LAYOUTS, default='shared',
                       help='process layout of each run (default shared: fastest, same '
                       'lockstep results)')
    _command_timeout_argument(study)
    _cluster_argument(study)
    study.set_defaults(func=cmd_study)
    sweep = sub.add_parser('sweep', help='run a parameter sweep on the cluster and map '
                           'where a published claim holds')
    sweep.add_argument('sweep', choices=['flywheel-sensitivity'])
    sweep.add_argument('--output', help='output folder (default results/sweep-<name>-<time>)')
    sweep.add_argument('--overwrite', action='store_true',
                       help='write into a named --output that exists')
    sweep.add_argument('--resume', action='store_true',
                       help='continue an interrupted sweep in its --output')
    _cluster_argument(sweep)
    sweep.set_defaults(func=cmd_sweep)
    traj = sub.add_parser('trajectory', help='write an experiment\'s reference as a CSV '
                          'for trajectory_publisher (trajectory_file)')
    traj.add_argument('experiment')
    traj.add_argument('--output', required=True, help='CSV file to write')
    traj.set_defaults(func=cmd_trajectory)
    tune = sub.add_parser('tune', help='re-run the tuning procedure of a study\'s laws '
                          '(plain loop) and rewrite their config files')
    tune.add_argument('study', choices=['flywheel', 'arm6'])
    tune.add_argument('--laws', nargs='*', choices=['pid', 'tarokh', 'dic', 'ddic'])
    tune.add_argument('--dry-run', action='store_true', help='do not rewrite config/')
    tune.add_argument('--pd-scale', type=float, default=1.0,
                      help='scale the shared PD part\'s bandwidth (sensitivity study; '
                      'needs --dry-run)')
    tune.add_argument('--output', help='folder for tuning.md (default '
                      'results/tuning-flywheel-<time>)')
    tune.add_argument('--overwrite', action='store_true',
                      help='write into a named --output that exists')
    tune.add_argument('--search', choices=['grid', 'optuna'], default='grid',
                      help='grid: the tuning procedure (docs/tuning.md); optuna: a '
                      'multi-objective search writing pareto_<law>.csv/png under --output')
    tune.add_argument('--trials', type=int, default=64, help='optuna: trials per law')
    tune.add_argument('--seed', type=int, default=0, help='optuna: sampler seed')
    tune.add_argument('--objectives', default='rms,chattering',
                      help='optuna: two of rms,max,chattering (path error mm; index N m)')
    tune.add_argument('--apply', type=int, metavar='INDEX', default=None,
                      help='optuna: write Pareto point INDEX into config/ (default: nothing '
                      'outside --output)')
    _cluster_argument(tune)
    tune.set_defaults(func=cmd_tune)
    from flexarm_control.evaluation.evaluate_command import register_cli as add_evaluate
    add_evaluate(sub)
    _add_replay_commands(sub)
    from flexarm_control.design import register_cli as add_designs
    from flexarm_control.experiments.cmm_design import register_cli as add_ptc_design
    design = sub.add_parser('design', help='controller design procedures')
    designs = design.add_subparsers(dest='design', required=True)
    add_designs(designs)
    add_ptc_design(designs)
    sub.add_parser('list', help='list the experiments').set_defaults(
        func=lambda args: print('\n'.join(_experiment_names())) or 0)
    return parser


def _command_timeout_argument(parser):
    parser.add_argument('--command-timeout', type=_command_timeout, metavar='SECONDS',
                        help='lockstep: wall time the simulator waits for each command '
                        'before it applies zero effort, as a drive\'s watchdog (default '
                        '0.5; more on a loaded machine, where a starved controller would '
                        'otherwise end the run in an error)')


def _command_timeout(text):
    value = _positive_seconds(text)
    if value > 60.0:  # the simulator's command_timeout parameter range
        raise argparse.ArgumentTypeError(f'must be at most 60 s (got {text!r})')
    return value


def _positive_seconds(text):
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f'must be a positive number of seconds (got {text!r})')
    return value


def _fifo_priority(text):
    try:
        value = int(text)
    except ValueError:
        value = -1
    if not 0 <= value <= 98:
        raise argparse.ArgumentTypeError(f'must be an integer 0..98 (got {text!r})')
    return value


#: The stop signals this process received (a KeyboardInterrupt can be lost: one raised
#: while the main thread runs a finalizer is printed and dropped by Python).
_SIGNALLED = []


def _terminate(signum, frame):
    _SIGNALLED.append(signum)
    raise KeyboardInterrupt


def main(argv=None):
    import signal
    args = build_parser().parse_args(argv)
    # SIGTERM as SIGINT: unwind, stopping every node process started (none is left). SIGINT
    # is set explicitly, as ros2 launch does: a shell without job control starts background
    # commands with SIGINT ignored, and Python then keeps it ignored.
    signal.signal(signal.SIGTERM, _terminate)
    signal.signal(signal.SIGINT, _terminate)
    try:
        code = args.func(args)
    except KeyboardInterrupt:
        code = None
    if code is None or _SIGNALLED:
        # Interrupted, even where the exception was lost and the command went on.
        from flexarm_control.experiments.ros_run import stop_all
        stop_all()
        print('flexarm: interrupted; every node process stopped', file=sys.stderr)
        return 130
    return code


if __name__ == '__main__':
    sys.exit(main())
