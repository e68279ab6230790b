"""
The evaluator's options, written once for the command line and the evaluator node.

Every option has one name: the Python keyword of
:func:`~flexarm_control.evaluation.pipeline.evaluate_bag` and the ROS parameter of the
``evaluator`` node; and one flag of ``flexarm evaluate``. :func:`add_arguments` builds the
argparse options, :func:`node_parameters` the node's parameter declarations, and
:func:`check_options` validates a set of values the same way for both, so the command and
the node accept and refuse the same things.
"""

from dataclasses import dataclass
import os

__all__ = ['Option', 'UsageError', 'OPTIONS', 'EVALUATION_OPTIONS', 'OUTPUT_OPTIONS',
           'add_arguments', 'from_arguments', 'node_parameters', 'from_parameters',
           'check_options', 'check_output_paths', 'INTERPOLATIONS', 'TIME_SOURCES',
           'GOAL_STARTS', 'DECODERS',
           'EFFORT_KEYWORDS']

INTERPOLATIONS = ('hold', 'linear')
TIME_SOURCES = ('stamp', 'receive')
GOAL_STARTS = ('measured', 'reference')
DECODERS = ('auto', 'numpy', 'deserialize')
#: ``effort`` values that are not topics.
EFFORT_KEYWORDS = ('auto', 'measured', 'reference', 'none')
CUTOFF_RANGE_HZ = (0.1, 1e6)


class UsageError(ValueError):
    """Options that do not go together (the command exits with 2)."""


@dataclass(frozen=True)
class Option:
    """
    One option.

    Attributes
    ----------
    name : str
        Python keyword and node parameter.
    flag : str
        Command-line flag.
    kind : {'str', 'names', 'float', 'paths'}
        ``names``: a comma-separated list (``a,b``); ``paths``: folders separated by
        ``os.pathsep``.
    default : object
        Value when not given (None: not given).
    choices : tuple of str
    help : str
    metavar : str or None
    group : {'what', 'how', 'output'}

    """

    name: str
    flag: str
    kind: str
    default: object
    choices: tuple = ()
    help: str = ''
    metavar: str = None
    group: str = 'how'


EVALUATION_OPTIONS = (
    Option('reference', '--reference', 'str', None, metavar='TOPIC[:FIELD]', group='what',
           help='reference topic: JointTrajectory goals, JointState set-points, a '
                'JointTrajectoryPoint field, a numeric array (Float64MultiArray ...) or a '
                'number (Float64, Int32 ...); default for flexarm bags /reference_trajectory'),
    Option('measured', '--measured', 'str', None, metavar='TOPIC[:FIELD]', group='what',
           help='measured topic (same kinds but trajectories); default for flexarm bags '
                '/joint_states; TOPIC:velocity compares velocities'),
    Option('topic', '--topic', 'str', None, metavar='TOPIC', group='what',
           help='one topic carrying both, e.g. a JointTrajectoryControllerState '
                '(reference/desired vs feedback/actual)'),
    Option('joints', '--joints', 'names', None, metavar='A,B', group='what',
           help='joints to evaluate, by name (default: all joints both topics carry); for '
                'topics that name no joints, the names of their columns'),
    Option('reference_names', '--reference-names', 'names', None, metavar='A,B',
           group='what', help='names for the columns of a reference that names no joints'),
    Option('measured_names', '--measured-names', 'names', None, metavar='A,B', group='what',
           help='names for the columns of a measurement that names no joints'),
    Option('msg_path', '--msg-path', 'paths', None, metavar='DIR', group='what',
           help='folder of .msg files (DIR/<package>/msg/<Type>.msg) for types the bag '
                f'does not define; several separated by {os.pathsep!r}'),
    Option('interp', '--interp', 'str', None, INTERPOLATIONS,
           help='reference at measurement times: sample-and-hold or linear (default: linear '
                'for JointTrajectory references, hold otherwise)'),
    Option('time_source', '--time', 'str', 'stamp', TIME_SOURCES,
           help='header stamp (default) or bag receive time; topics without usable stamps '
                'fall back to receive time with a notice'),
    Option('goal_from', '--goal-from', 'str', 'measured', GOAL_STARTS,
           help='JointTrajectory goals: a new goal is followed from the measured position '
                '(default, as joint_trajectory_controller) or from the previous reference '
                '(its interpolate_from_desired_state)'),
    Option('effort', '--effort', 'str', 'auto', metavar='SOURCE',
           help="signal for the chattering index: auto (default: measured effort, a "
                "controller state's output), measured, reference, none, or TOPIC[:FIELD]"),
    Option('cutoff_hz', '--cutoff', 'float', 20.0, metavar='HZ',
           help='chattering-index high-pass cut-off, Hz (default 20)'),
    Option('unit', '--unit', 'str', None,
           help='unit of the compared values (default: rad for positions, rad/s for '
                'velocities, N·m for efforts)'),
    Option('effort_unit', '--effort-unit', 'str', 'N·m',
           help='unit of the effort signal (default N·m)'),
    Option('kinematics', '--kinematics', 'str', None, metavar='MODEL',
           help='end-effector path error: none, scara (the flywheel study\'s arm), '
                'scara:L1,L2 (planar two-link arm, m) or xy (two linear axes, m); default: '
                'scara for flexarm bags with two joints, none otherwise'),
    Option('decoder', '--decoder', 'str', 'auto', DECODERS,
           help='auto (default): numpy fast path where layouts allow; deserialize: always '
                'full deserialization; numpy: fail if the fast path cannot'),
)

OUTPUT_OPTIONS = (
    Option('json', '--json', 'str', None, metavar='FILE', group='output',
           help='write the metrics as JSON'),
    Option('csv', '--csv', 'str', None, metavar='FILE', group='output',
           help='write the metrics as CSV'),
    Option('markdown', '--markdown', 'str', None, metavar='FILE', group='output',
           help='write the metrics as Markdown'),
    Option('output_dir', '--output', 'str', None, metavar='DIR', group='output',
           help='folder for CSV/JSON/Markdown tables, PNG plots and results.json'),
    Option('save_results', '--save-results', 'str', None, metavar='FILE', group='output',
           help='save a results file to merge with `flexarm results`'),
    Option('label', '--label', 'str', None, group='output',
           help='name of this run in results files (default: the bag name)'),
)

OPTIONS = EVALUATION_OPTIONS + OUTPUT_OPTIONS
_BY_NAME = {option.name: option for option in OPTIONS}


def _convert(option, value):
    """Turn a command-line or parameter value into the Python value (None: not given)."""
    if value is None or value == '':
        return None
    if option.kind == 'names':
        if isinstance(value, (list, tuple)):
            names = [str(v).strip() for v in value]
        else:
            names = [name.strip() for name in str(value).split(',')]
        names = [name for name in names if name]
        return tuple(names) or None
    if option.kind == 'paths':
        if isinstance(value, (list, tuple)):
            return tuple(str(v) for v in value if str(v))
        return tuple(p for p in str(value).split(os.pathsep) if p) or None
    if option.kind == 'float':
        return float(value)
    return str(value)


def add_arguments(parser):
    """Add every option to an argparse parser, in its group; return the groups."""
    titles = {'what': 'what to compare', 'how': 'how', 'output': 'output'}
    groups = {key: parser.add_argument_group(title) for key, title in titles.items()}
    for option in OPTIONS:
        kwargs = {'dest': option.name, 'default': None, 'help': option.help}
        if option.choices:
            kwargs['choices'] = list(option.choices)
        if option.metavar:
            kwargs['metavar'] = option.metavar
        if option.kind == 'float':
            kwargs['type'] = float
        groups[option.group].add_argument(option.flag, **kwargs)
    return groups


def from_arguments(args):
    """
    Return the given options of parsed arguments.

    Returns
    -------
    evaluation : dict
        Keywords for ``evaluate_bag`` (only options that were given).
    output : dict
        The output options (None where not given).

    """
    evaluation = {}
    for option in EVALUATION_OPTIONS:
        value = _convert(option, getattr(args, option.name, None))
        if value is not None:
            evaluation[option.name] = value
    output = {option.name: _convert(option, getattr(args, option.name, None))
              for option in OUTPUT_OPTIONS}
    return evaluation, output


def node_parameters():
    """
    Return the node's parameter declarations.

    Returns
    -------
    list of tuple
        ``(name, default, description, choices)``; strings and lists default to ``''``
        (not given), ``cutoff_hz`` to 20.0.

    """
    out = []
    for option in OPTIONS:
        default = option.default if option.kind == 'float' else (option.default or '')
        choices = list(option.choices) + [''] if option.choices and not option.default \
            else list(option.choices) or None
        out.append((option.name, default, f'{option.flag}: {option.help}', choices))
    return out


def from_parameters(values):
    """Split node parameter values like :func:`from_arguments` (``''``: not given)."""
    evaluation, output = {}, {}
    for option in EVALUATION_OPTIONS:
        value = _convert(option, values.get(option.name))
        if value is not None and value != option.default:
            evaluation[option.name] = value
    for option in OUTPUT_OPTIONS:
        output[option.name] = _convert(option, values.get(option.name))
    return evaluation, output


def check_options(options):
    """
    Validate evaluation options; return them with defaults filled in.

    Parameters
    ----------
    options : dict
        Keywords of ``evaluate_bag`` (any subset of :data:`EVALUATION_OPTIONS`).

    Returns
    -------
    dict
        Every evaluation option, normalised (names as tuples).

    Raises
    ------
    ValueError
        An unknown option, a value outside its choices, a cut-off out of range or bad
        kinematics.
    UsageError
        ``--topic`` with a field or together with both topics, or only one of
        ``--reference``/``--measured``.

    """
    unknown = [name for name in options if name not in _BY_NAME or
               _BY_NAME[name] in OUTPUT_OPTIONS]
    if unknown:
        raise ValueError(f'unknown option {unknown[0]!r}')
    values = {option.name: option.default for option in EVALUATION_OPTIONS}
    for name, value in options.items():
        values[name] = value if value is None else _convert(_BY_NAME[name], value)
        if values[name] is None:
            values[name] = _BY_NAME[name].default
    for option in EVALUATION_OPTIONS:
        value = values[option.name]
        if option.choices and value is not None and value not in option.choices:
            raise ValueError(f'{option.flag} must be one of {", ".join(option.choices)} '
                             f'(got {value!r})')
    cutoff = values['cutoff_hz']
    low, high = CUTOFF_RANGE_HZ
    if not (low <= cutoff <= high):
        raise ValueError(f'--cutoff must be between {low:g} and {high:g} Hz (got {cutoff!r})')
    from flexarm_control.evaluation.kinematics import parse_kinematics
    parse_kinematics(values['kinematics'])
    if values['topic']:
        if ':' in values['topic']:
            raise UsageError(f'--topic takes a topic without field, got {values["topic"]!r}')
        if values['reference'] and values['measured']:
            raise UsageError('give --topic, or --reference and --measured, not all three')
    elif bool(values['reference']) != bool(values['measured']):
        raise UsageError('give both --reference and --measured (or --topic for one topic that '
                         'carries both; neither for a bag flexarm recorded)')
    return values


def check_output_paths(output):
    """
    Refuse output files whose folder does not exist, before any work is done.

    Raises
    ------
    ValueError
        Naming the option and the missing folder.

    """
    from flexarm_control.user_errors import check_output_file, check_output_folder
    for option in OUTPUT_OPTIONS:
        path = output.get(option.name)
        if not path or option.name == 'label':
            continue
        if option.name == 'output_dir':
            check_output_folder(path, option.flag)  # a file there, a file on the way
            continue
        check_output_file(path, option.flag)
