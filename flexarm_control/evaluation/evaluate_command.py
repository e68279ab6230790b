"""
The ``flexarm evaluate`` and ``flexarm results`` sub-commands.

``flexarm evaluate BAG`` scores joint tracking in any ROS 2 bag through the one evaluation
pipeline (:func:`~flexarm_control.evaluation.pipeline.evaluate_bag`); without topic options
it scores a bag this project recorded (its topics and kinematics are the defaults). The
options are those of :mod:`.options`, shared with the evaluator node; see
``docs/evaluator.md``. ``flexarm results A.json B.json ...`` merges saved results files into
one comparison table.
"""

import argparse
import os
import shutil
import sys

__all__ = ['register_cli', 'cmd_evaluate', 'cmd_results']

_EPILOG = """examples:
  flexarm evaluate BAG                      # a bag flexarm recorded
  flexarm evaluate BAG --list-topics
  flexarm evaluate BAG --reference /forward_position_controller/commands --measured /joint_states
  flexarm evaluate BAG --topic /joint_trajectory_controller/controller_state --save-results a.json
  flexarm evaluate robot.mcap --reference /arm/joint_trajectory --measured /joint_states \\
      --joints shoulder,elbow --time receive --output report/
  flexarm evaluate humble_bag --topic /arm/state --msg-path ~/ws/src
  flexarm evaluate runs/ --recursive --csv fleet.csv   # every bag under runs/, merged
  flexarm results a.json b.json --metric rms,max --markdown comparison.md
"""


def _names(text):
    return [name.strip() for name in text.split(',') if name.strip()] if text else None


def _fail(message, code=1):
    print(f'flexarm: {" ".join(str(message).split())}', file=sys.stderr)
    return code


def _label(args):
    return args.label or os.path.basename(os.path.normpath(args.bag))


def _list_topics(args):
    from flexarm_control.evaluation.bag_source import open_bag
    from flexarm_control.evaluation.joint_series import joint_topics
    msg_path = [p for p in (args.msg_path or '').split(os.pathsep) if p]
    with open_bag(args.bag, msg_path) as source:
        print(f'{args.bag}: {source.describe()}')
        rows = [('topic', 'type', 'messages', 'joint data')]
        rows += [(t, m, '?' if c is None else str(c), d) for t, m, c, d in joint_topics(source)]
        notices = list(source.notices)
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    # Only a terminal has a width to respect; piped output keeps every reason whole.
    limit = shutil.get_terminal_size((0, 0)).columns if sys.stdout.isatty() else 0
    for row in rows:
        line = '  '.join(cell.ljust(widths[i]) if i < 3 else cell for i, cell in enumerate(row))
        if limit and len(line) > limit:
            line = line[:max(limit - 1, 0)] + '…'
        print(line)
    for notice in notices:
        print(f'flexarm: note: {notice}', file=sys.stderr)
    return 0


def _evaluate(args):
    from flexarm_control.evaluation import pipeline
    from flexarm_control.evaluation.options import (
        check_options, check_output_paths, from_arguments)
    from flexarm_control.evaluation.progress import reading_bar
    from flexarm_control.evaluation.report import format_report, write_outputs, write_tables
    from flexarm_control.evaluation.results import save_results

    def progress_factory(total, label):
        return reading_bar(total, label, enabled=args.progress)

    options, output = from_arguments(args)
    check_options(options)
    check_output_paths(output)
    evaluation = pipeline.evaluate_bag(args.bag, progress_factory=progress_factory, **options)
    label = _label(args)
    for notice in evaluation.notices:
        print(f'flexarm: note: {notice}', file=sys.stderr)
    print(format_report(evaluation, title=args.bag))
    for path in write_tables(evaluation.result, output['json'], output['csv'],
                             output['markdown'], title=label):
        print(f'metrics written to {path}')
    if output['output_dir']:
        write_outputs(evaluation, output['output_dir'], label, title=label)
        print(f'tables, plots and results.json in {output["output_dir"]}')
    if output['save_results']:
        save_results(output['save_results'], evaluation.result, label, evaluation.settings,
                     evaluation.notices)
        print(f'results saved to {output["save_results"]}')
    return 0


def _evaluate_fleet(args):
    from flexarm_control.cluster import ClusterError, parse_cluster
    from flexarm_control.evaluation import fleet
    from flexarm_control.evaluation.options import (
        check_options, check_output_paths, from_arguments, UsageError)
    options, output = from_arguments(args)
    check_options(options)
    for key, flag in (('output_dir', '--output'), ('save_results', '--save-results')):
        if output[key]:
            raise UsageError(f'{flag} is for one bag; with --recursive write the merged '
                             'table with --json, --csv or --markdown')
    check_output_paths(output)
    try:
        parse_cluster(args.cluster)
    except ClusterError as exc:
        raise UsageError(str(exc)) from None
    if not os.path.isdir(args.bag):
        raise UsageError(f'{args.bag} is not a folder (--recursive evaluates every bag '
                         'under one)')
    progress = args.progress if args.progress is not None else sys.stderr.isatty()
    records, failures = fleet.evaluate_fleet(args.bag, options, cluster=args.cluster,
                                             progress=progress or None)
    if records:
        print(fleet.format_fleet_table(records))
    for failure in failures:
        print(f'flexarm: {failure.name}: {failure.error}', file=sys.stderr)
    for key, write in (('json', lambda p: fleet.write_fleet_json(records, failures, p)),
                       ('csv', lambda p: fleet.write_fleet_csv(records, p)),
                       ('markdown', lambda p: fleet.write_fleet_markdown(records, failures,
                                                                         p))):
        if output[key]:
            write(output[key])
            print(f'merged table written to {output[key]}')
    print(f'{len(records)} bags evaluated, {len(failures)} failed')
    if not records:
        return _fail(f'no bag under {args.bag} could be evaluated' if failures
                     else f'no bags under {args.bag}')
    return 0


def _guarded(function, args):
    """Run a command; every failure becomes one line on stderr and a non-zero exit."""
    from flexarm_control.evaluation.errors import BagError
    from flexarm_control.evaluation.options import UsageError
    from flexarm_control.user_errors import UsageError as PathUsageError
    try:
        return function(args)
    except (UsageError, PathUsageError) as exc:  # options, or an output path (exit 2)
        return _fail(exc, 2)
    except (BagError, ValueError) as exc:
        return _fail(exc)
    except OSError as exc:  # an output file that cannot be written, a full disk
        from flexarm_control.user_errors import describe_os_error
        return _fail(describe_os_error(exc))
    except KeyboardInterrupt:
        return _fail('interrupted', 130)
    except Exception as exc:  # never a traceback for the user; FLEXARM_DEBUG shows it
        if os.environ.get('FLEXARM_DEBUG'):
            raise
        return _fail(f'internal error ({type(exc).__name__}: {" ".join(str(exc).split())}); '
                     'run with FLEXARM_DEBUG=1 for the traceback and please report it')


def cmd_evaluate(args):
    """Evaluate a bag; print the report; return the exit code."""
    if args.list_topics:
        return _guarded(_list_topics, args)
    if args.recursive:
        return _guarded(_evaluate_fleet, args)
    return _guarded(_evaluate, args)


def _results(args):
    from flexarm_control.evaluation.results import (
        format_comparison, load_results, METRICS, write_comparison_csv, write_comparison_json,
        write_comparison_markdown)
    metrics = _names(args.metric) or ['rms', 'max', 'ei']
    if metrics == ['all']:
        metrics = list(METRICS)
    unknown = [m for m in metrics if m not in METRICS]
    if unknown:
        return _fail(f'unknown metric {unknown[0]!r}; choose from {", ".join(METRICS)} or all', 2)
    records = [load_results(path) for path in args.files]
    print(format_comparison(records, metrics))
    if args.csv:
        write_comparison_csv(records, args.csv)
        print(f'comparison written to {args.csv}')
    if args.markdown:
        write_comparison_markdown(records, args.markdown, metrics)
        print(f'comparison written to {args.markdown}')
    if args.json:
        write_comparison_json(records, args.json)
        print(f'comparison written to {args.json}')
    return 0


def cmd_results(args):
    """Merge results files into one comparison table; return the exit code."""
    return _guarded(_results, args)


def register_cli(subparsers):
    """Add ``flexarm evaluate`` and ``flexarm results`` to the command's sub-parsers."""
    from flexarm_control.evaluation.options import add_arguments
    ev = subparsers.add_parser(
        'evaluate', help='score joint tracking in a bag (any ROS 2 robot)',
        description='Score joint tracking in a rosbag2 (mcap or sqlite3, Humble to Jazzy). '
                    'Without --reference/--measured/--topic: a bag recorded by flexarm '
                    '(/reference_trajectory against /joint_states).',
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    ev.add_argument('bag', help='bag directory, or a bare .mcap/.db3 file')
    groups = add_arguments(ev)
    groups['what'].add_argument('--list-topics', action='store_true',
                                help='list the topics and what joint data each carries, then '
                                     'exit')
    groups['output'].add_argument(
        '--progress', action=argparse.BooleanOptionalAction, default=None,
        help='progress bar on stderr (default: on a terminal, for long bags)')
    fleet = ev.add_argument_group('fleet (every bag under a folder)')
    fleet.add_argument('--recursive', action='store_true',
                       help='BAG is a folder: evaluate every bag under it with the same '
                            'options, one cluster task each; --json/--csv/--markdown write '
                            'the merged table (a row per bag and signal)')
    fleet.add_argument('--cluster', default='local', metavar='local[:N]|tcp://HOST:PORT',
                       help='where the bags are evaluated with --recursive (default: one '
                            'worker per core on 127.0.0.1)')
    ev.set_defaults(func=cmd_evaluate)

    res = subparsers.add_parser(
        'results', help='merge saved evaluation results into one comparison table',
        description='Line up results files written by `flexarm evaluate --save-results`: one '
                    'row per run, one column per signal, one table per metric.')
    res.add_argument('files', nargs='+', metavar='RESULTS.json')
    res.add_argument('--metric', default='rms,max,ei',
                     help='comma list of max, rms, ei, mean, std, samples, chattering, or all '
                          '(default rms,max,ei)')
    res.add_argument('--csv', metavar='FILE', help='write every statistic as long-form CSV')
    res.add_argument('--markdown', metavar='FILE', help='write the tables as Markdown')
    res.add_argument('--json', metavar='FILE', help='write all runs as one JSON file')
    res.set_defaults(func=cmd_results)
