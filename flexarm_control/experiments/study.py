"""
One shape for a study: what a study module fills in, and the one runner of every study.

A study is a module (registered in :data:`flexarm_control.experiments.STUDIES`) that
defines

* ``experiments()`` -> ``{name: Experiment}``: every experiment of the study (``flexarm
  list``, ``flexarm run NAME``);
* ``evaluate(experiment, recording)``: the metrics of one run (plain loop or bag);
* ``study_experiments(**selection)`` -> list of Experiment: the runs of the whole study
  (default: every experiment, by name);
* ``row(experiment, evaluation)`` -> dict: the run's table row; it has a ``'name'``
  (default: the evaluation itself, when it is a mapping);
* ``traces(experiment, recording, evaluation)`` -> dict: figure data this run adds
  (default: none);
* ``tables(rows, run)`` -> :class:`StudyTables`: ``study.md``, ``study.json`` and
  ``runs.csv`` from the rows (sorted by name) and the :class:`StudyRun`;
* ``figures(rows, traces, output_dir)`` -> list of paths: the PNG figures; or
  ``figure_jobs(rows, traces)`` -> list of ``(file name, function, args)``, each
  ``function(*args, path)`` drawing one figure (:func:`draw_figures`: the study's workers
  draw them side by side), with ``figures = figure_writer(figure_jobs)``;

and optionally ``prepare(context, **selection)`` (work before the runs, e.g. the flywheel
study's friction identification; ``context`` is a :class:`StudyRun` without wall time),
``RUN_OPTIONS`` (keyword arguments of :func:`~.ros_run.run_through_ros` the study's ROS
runs need, e.g. ``{'command_path': 'mux'}``) and ``write_reports(experiment, evaluation,
recording, output_dir)`` (``flexarm run``'s per-run files).

:func:`run_study` runs any such module: ``prepare``, every run (one task each on a Dask
cluster, :mod:`flexarm_control.cluster`; through ROS or the plain loop), then the tables
and the figures; :func:`run_studies` runs several on one cluster. The helpers the tables share
(:func:`find_row`, :func:`format_fixed`, :func:`format_significant`) are here too.
"""

from dataclasses import dataclass, field
import csv
import functools
import inspect
import json
import math
import os
import time

from flexarm_control.provenance import provenance


@dataclass(frozen=True)
class StudyRun:
    """
    How a study was run (what its tables say about the run).

    Attributes
    ----------
    output_dir : str
        The study's folder (ROS runs in ``runs/<experiment>/``).
    through_ros : bool
        Lockstep ROS runs, or the plain-Python loop.
    cluster : str or distributed.Client
        Where the runs execute (:mod:`flexarm_control.cluster`: ``local[:N]``,
        ``tcp://HOST:PORT`` or an open Client).
    progress : bool or callable(str) or None
        The progress bar (True), one line per finished run, or nothing.
    layout : str
        Process layout of the ROS runs.
    ros_options : dict
        Keyword arguments of every ROS run
        (:func:`~flexarm_control.experiments.ros_run.run_through_ros`), e.g. the command
        line's ``node_parameters``; a run's own options win.
    runs : int
        Number of runs (0 before they are chosen).
    wall_s : float
        Wall time from the start of ``prepare`` to the end of the last run, s (0 before).

    """

    output_dir: str
    through_ros: bool
    cluster: object = 'local'
    progress: object = True
    layout: str = 'shared'
    ros_options: dict = field(default_factory=dict)
    runs: int = 0
    wall_s: float = 0.0

    @property
    def runs_dir(self):
        """str: parent folder of the ROS runs' bags and logs."""
        return os.path.join(self.output_dir, 'runs')

    def run_many(self, experiments, on_result, evaluate=None, **options):
        """Run experiments as the study runs its own (:func:`.execution.run_many`)."""
        from flexarm_control.experiments.execution import run_many
        options['ros_options'] = {**self.ros_options, **(options.get('ros_options') or {})}
        return run_many(experiments, on_result, through_ros=self.through_ros,
                        output_dir=self.runs_dir, cluster=self.cluster,
                        progress=self.progress, layout=self.layout, evaluate=evaluate,
                        **options)


@dataclass
class StudyTables:
    """
    A study's three files.

    Attributes
    ----------
    markdown : list of str
        Lines of ``study.md``.
    document : dict
        ``study.json``.
    csv_rows : list of dict
        Rows of ``runs.csv``.
    csv_fields : list of str, optional
        Its columns; default: the sorted union of the rows' keys.
    json_indent : int
        Indentation of ``study.json``.

    """

    markdown: list
    document: dict
    csv_rows: list = field(default_factory=list)
    csv_fields: list = None
    json_indent: int = 2


def write_tables(tables, output_dir):
    """Write ``study.md``, ``study.json`` and ``runs.csv``; return their paths by kind."""
    paths = {'markdown': os.path.join(output_dir, 'study.md'),
             'json': os.path.join(output_dir, 'study.json'),
             'csv': os.path.join(output_dir, 'runs.csv')}
    with open(paths['markdown'], 'w', encoding='utf-8') as f:
        f.write('\n'.join(tables.markdown))
    with open(paths['json'], 'w', encoding='utf-8') as f:
        document = tables.document
        if isinstance(document, dict):  # where the numbers came from (code, numpy, CPU)
            document = {**document, 'provenance': provenance()}
        json.dump(document, f, indent=tables.json_indent, default=float)
    fields = tables.csv_fields
    if fields is None:
        fields = sorted({k for r in tables.csv_rows for k in r}) or ['name']
    with open(paths['csv'], 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=fields)
        writer.writeheader()
        writer.writerows(tables.csv_rows)
    return paths


def _hook(module, name, default=None):
    return getattr(module, name, default)


def _split_selection(module, selection):
    """Hand each selection keyword to the hook that names it; refuse the others."""
    hooks = {name: _hook(module, name) for name in ('prepare', 'study_experiments')}
    out = {name: {} for name in hooks}
    for key, value in selection.items():
        takers = [name for name, hook in hooks.items()
                  if hook is not None and key in inspect.signature(hook).parameters]
        if not takers:
            raise ValueError(f'study {module.STUDY}: unknown option {key!r}')
        for name in takers:
            out[name][key] = value
    return out


def run_study(module, output_dir, through_ros=True, cluster='local', progress=True,
              layout='shared', resume=False, ros_options=None, **selection):
    """
    Run a whole study and write its tables and figures into ``output_dir``.

    Each run is one task on the cluster; its table row and figure data are written to
    ``runs/<experiment>/result.json`` and ``result.pkl`` as it completes, so nothing done
    is lost: ``resume`` skips the runs whose results exist. A run that fails is reported
    (``failures.json``) and the others go on; the tables then hold the runs that completed.

    Parameters
    ----------
    module : module or str
        The study module, or its command-line name.
    output_dir : str
        Receives ``study.md``, ``study.json``, ``runs.csv``, the figures and
        ``runs/<experiment>/`` (each run's result; ROS runs: its bag and node logs).
    through_ros : bool
        Lockstep runs through the nodes (default) or the plain-Python loop.
    cluster : str or distributed.Client
        Where the runs execute: ``local[:N]`` (default: one worker per core),
        ``tcp://HOST:PORT``, or an open Client (:mod:`flexarm_control.cluster`).
    progress : bool or callable(str) or None
        The progress bar, one line per finished run, or nothing.
    layout : {'shared', 'controllers', 'isolated'}
        Process layout of the ROS runs (:mod:`flexarm_control.experiments.ros_run`).
    resume : bool
        Keep the results of an earlier, interrupted run of this study in ``output_dir``.
    ros_options : dict, optional
        Keyword arguments of every ROS run
        (:func:`~flexarm_control.experiments.ros_run.run_through_ros`), e.g.
        ``{'node_parameters': {'plant_simulator': {'command_timeout': 10.0}}}``; the
        study's own (``RUN_OPTIONS``) win.
    **selection
        The study's own options (e.g. ``laws``), each given to the hook
        (``study_experiments`` or ``prepare``) that takes it.

    Returns
    -------
    StudyResult
        ``rows`` (one per completed run, in name order), ``failures`` and ``resumed``
        (the runs taken from earlier results).

    Raises
    ------
    ValueError
        An option the study does not take.

    """
    from flexarm_control.cluster import open_client
    if isinstance(module, str):
        from flexarm_control.experiments import study_module
        module = study_module(module)
    options = _split_selection(module, selection)
    os.makedirs(output_dir, exist_ok=True)
    with open_client(cluster, preload=_worker_preload([module])) as client:
        context = StudyRun(output_dir, bool(through_ros), client, progress, layout,
                           dict(ros_options or {}))
        t0 = time.monotonic()
        prepare = _hook(module, 'prepare')
        if prepare is not None:
            prepare(context, **options['prepare'])
        choose = _hook(module, 'study_experiments')
        if choose is None:
            table = module.experiments()
            experiments = [table[name] for name in sorted(table)]
        else:
            experiments = list(choose(**options['study_experiments']))
        row = _hook(module, 'row', lambda experiment, evaluation: evaluation)
        trace = _hook(module, 'traces', lambda experiment, recording, evaluation: None)
        rows, traces, resumed = [], {}, []
        todo = []
        for experiment in experiments:
            done = load_run_result(context.runs_dir, experiment.name) if resume else None
            if done is None:
                todo.append(experiment)
            else:
                rows.append(done['row'])
                traces.update(done['traces'] or {})
                resumed.append(experiment.name)
        if resumed and progress:
            _say(progress, f'resuming: {len(resumed)} of {len(experiments)} runs have '
                           'results already')

        def on_result(experiment, _, result):
            save_run_result(context.runs_dir, experiment.name, result)
            rows.append(result['row'])
            traces.update(result['traces'])

        ros_options = dict(_hook(module, 'RUN_OPTIONS', None) or {}) if through_ros else {}
        # Each run's row and figure data are made where it ran: only they travel back, not
        # its recording (a 4,501-sample flywheel run pickles to about 1 MB).
        failures = context.run_many(todo, on_result,
                                    evaluate=functools.partial(_run_result, module.evaluate,
                                                               row, trace),
                                    ros_options=ros_options, raise_failures=False,
                                    keep_recording=False,
                                    label=f'study {getattr(module, "STUDY", "")}'.strip())
        rows.sort(key=lambda r: r['name'])
        with open(os.path.join(output_dir, 'failures.json'), 'w', encoding='utf-8') as f:
            json.dump([{'name': x.name, 'error': x.error} for x in failures], f, indent=2)
        run = StudyRun(output_dir, context.through_ros, cluster if isinstance(cluster, str)
                       else 'client', progress, layout, context.ros_options,
                       runs=len(experiments), wall_s=time.monotonic() - t0)
        # Inside the cluster's lifetime: its workers draw the figures.
        if rows:
            try:
                write_tables(module.tables(rows, run), output_dir)
                jobs = _hook(module, 'figure_jobs')
                if jobs is None:
                    module.figures(rows, traces, output_dir)
                else:
                    draw_figures(jobs(rows, traces), output_dir, client)
            except (KeyError, TypeError, ValueError, IndexError) as exc:
                if not failures:
                    raise
                _say(progress or print, f'tables not written: they need every run ({exc}); '
                                        'rerun the failed ones with --resume')
    return StudyResult(rows, failures, resumed)


def run_studies(studies, output_dir, through_ros=True, cluster='local', progress=True,
                layout='shared', resume=False, on_study=None, ros_options=None):
    """
    Run several studies on one cluster, each into ``output_dir/<study>``.

    The same as one :func:`run_study` per study, in the order given, except that the
    cluster starts once and its workers keep what they imported (Dask, the plants,
    matplotlib): on this project's 2-core machine the three paper studies took 0.6-0.8 of
    the time of three commands (``docs/performance.md``).

    Parameters
    ----------
    studies : sequence of str or module
        The studies' command-line names (or modules with a ``STUDY`` name), each at most
        once.
    output_dir : str
        Receives one folder per study, named as the study.
    through_ros, cluster, progress, layout, resume, ros_options
        As for :func:`run_study` (``resume`` continues each study in its folder).
    on_study : callable(name, StudyResult, seconds), optional
        Called after each study (e.g. to print its summary while the next one runs).

    Returns
    -------
    dict
        ``{study name: StudyResult}``, in the order given.

    Raises
    ------
    ValueError
        An unknown study, or one named twice.

    """
    from flexarm_control.cluster import open_client
    from flexarm_control.experiments import study_module
    modules = {}
    for study in studies:
        module = study_module(study) if isinstance(study, str) else study
        name = study if isinstance(study, str) else module.STUDY
        if name in modules:
            raise ValueError(f'study {name} named twice')
        modules[name] = module
    results = {}
    with open_client(cluster, preload=_worker_preload(modules.values())) as client:
        for name, module in modules.items():
            t0 = time.monotonic()
            results[name] = run_study(module, os.path.join(output_dir, name),
                                      through_ros=through_ros, cluster=client,
                                      progress=progress, layout=layout, resume=resume,
                                      ros_options=ros_options)
            if on_study is not None:
                on_study(name, results[name], time.monotonic() - t0)
    return results


def _worker_preload(modules):
    # What a local cluster's workers import first (experiments.worker_modules) for the
    # registered studies among these; any other study's runs import what they need.
    from flexarm_control.experiments import STUDIES, worker_modules
    return worker_modules([name for name in (_hook(module, 'STUDY') for module in modules)
                           if name in STUDIES])


def _run_result(evaluate, row, trace, experiment, recording):
    """Return a run's table row and figure data (the study task's evaluation, in a worker)."""
    evaluation = evaluate(experiment, recording)
    return {'row': row(experiment, evaluation),
            'traces': trace(experiment, recording, evaluation) or {}}


def draw_figures(jobs, output_dir, client=None):
    """
    Draw figure jobs into ``output_dir``; return the paths.

    Parameters
    ----------
    jobs : sequence of (str, callable, tuple)
        ``(file name, function, args)``: ``function(*args, path)`` draws one figure into
        ``path`` (a file name or a binary file object), e.g. with
        :func:`~flexarm_control.evaluation.report.save_figure`.
    output_dir : str
        Where the files go.
    client : distributed.Client, optional
        With two jobs or more, the cluster's workers draw them side by side (a figure is
        seconds of matplotlib) and send back the bytes, which are written here: the
        workers need not see ``output_dir``. A job that fails there is drawn here again,
        so its error is raised as it would be without a cluster.

    """
    jobs = list(jobs)
    paths = [os.path.join(output_dir, name) for name, _, _ in jobs]
    remote = []
    if client is not None and len(jobs) > 1:
        from flexarm_control.cluster import run_tasks

        def write(index, data):
            with open(paths[index], 'wb') as f:
                f.write(data)
            remote.append(index)
        # One at a time per worker: the next figure goes to the first worker that is free.
        run_tasks([(name, figure_bytes, (function, args)) for name, function, args in jobs],
                  write, cluster=client, progress=None, raise_failures=False,
                  label='figures', in_flight='threads')
    for index, (_, function, args) in enumerate(jobs):
        if index not in remote:
            function(*args, paths[index])
    return paths


def figure_writer(figure_jobs):
    """
    Return a study's ``figures(rows, traces, output_dir)``: its ``figure_jobs`` drawn here.

    The figures are those :func:`run_study` has the cluster draw (:func:`draw_figures`);
    ``figures`` returns their paths.
    """
    def figures(rows, traces, output_dir):
        return draw_figures(figure_jobs(rows, traces), output_dir)
    figures.__doc__ = (f'Write the figures of :func:`{figure_jobs.__name__}` into '
                       '``output_dir``; return their paths.')
    return figures


def figure_bytes(function, args):
    """Return the bytes of the file ``function(*args, file)`` draws (a figure task)."""
    import io
    buffer = io.BytesIO()
    function(*args, buffer)
    return buffer.getvalue()


@dataclass
class StudyResult:
    """What :func:`run_study` did: the rows, the failed runs, the resumed runs."""

    rows: list
    failures: list
    resumed: list


def _say(progress, text):
    (progress if callable(progress) else print)(text)


RESULT_PICKLE = 'result.pkl'


def save_run_result(runs_dir, name, result):
    """Write one run's row and figure data (``runs/<name>/result.json``, ``result.pkl``)."""
    import pickle
    folder = os.path.join(runs_dir, name)
    os.makedirs(folder, exist_ok=True)
    with open(os.path.join(folder, 'result.json'), 'w', encoding='utf-8') as f:
        json.dump({'row': result['row'], 'provenance': provenance()}, f, indent=2,
                  default=_jsonable)
    temporary = os.path.join(folder, RESULT_PICKLE + '.partial')
    with open(temporary, 'wb') as f:
        pickle.dump(result, f)
    os.replace(temporary, os.path.join(folder, RESULT_PICKLE))  # whole or absent


def load_run_result(runs_dir, name):
    """Return a run's saved result, or None if it has none (or an unreadable one)."""
    import pickle
    path = os.path.join(runs_dir, name, RESULT_PICKLE)
    try:
        with open(path, 'rb') as f:
            return pickle.load(f)
    except (OSError, EOFError, pickle.UnpicklingError, AttributeError, ImportError):
        return None


def _jsonable(value):
    try:
        return float(value)
    except (TypeError, ValueError):
        return str(value)


def study_runner(module_name):
    """
    Return a module's ``run_study(output_dir, ...)``: :func:`run_study` on that module.

    Parameters
    ----------
    module_name : str
        The study module's ``__name__``.

    """
    def run(output_dir, through_ros=True, cluster='local', progress=True, layout='shared',
            resume=False, ros_options=None, **selection):
        import importlib
        return run_study(importlib.import_module(module_name), output_dir,
                         through_ros=through_ros, cluster=cluster, progress=progress,
                         layout=layout, resume=resume, ros_options=ros_options,
                         **selection)
    run.__doc__ = (f'Run the whole study of ``{module_name}`` (see '
                   ':func:`flexarm_control.experiments.study.run_study`).')
    return run


# ------------------------------------------------------------------ table helpers
def find_row(rows, **match):
    """Return the first row whose items equal ``match``, or None."""
    for row in rows:
        if all(row.get(k) == v for k, v in match.items()):
            return row
    return None


def format_fixed(value, digits=3, scientific=(1e-3, 1e5)):
    """
    Format a number with ``digits`` decimals ('–' for None or NaN; strings as they are).

    ``scientific``: ``(below, above)``, magnitudes outside which ``digits`` -decimal
    scientific notation is used (None: never).
    """
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return '–'
    if isinstance(value, str):
        return value
    if scientific is not None and value != 0.0 and (
            abs(value) >= scientific[1] or abs(value) < scientific[0]):
        return f'{value:.{digits}e}'
    return f'{value:.{digits}f}'


def format_significant(value, digits=3):
    """
    Format a number to about ``digits`` significant digits ('–' for None).

    Below 1: ``digits`` significant digits; from 1 on: ``digits`` decimals, trailing zeros
    dropped; below 1e-3 or from 1e4 on: scientific with ``digits - 1`` decimals.
    """
    if value is None:
        return '–'
    if isinstance(value, str):
        return value
    if value != 0.0 and (abs(value) >= 1e4 or abs(value) < 1e-3):
        return f'{value:.{digits - 1}e}'
    return f'{value:.{digits}g}' if abs(value) < 1 else f'{value:.{digits}f}'.rstrip('0') \
        .rstrip('.')


def run_mode(run, ros='ROS lockstep', plain='plain loop'):
    """Return the label of a run's mode."""
    return ros if run.through_ros else plain
