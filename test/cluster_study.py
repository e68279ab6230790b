"""A small study in the shape every study has, for the cluster tests: four short runs."""

import dataclasses

from flexarm_control.experiments import flywheel
from flexarm_control.experiments.study import StudyTables

STUDY = 'tiny'
SECONDS = 0.4


def experiments():
    """Four short flywheel runs: PID and DIC, spring on and off."""
    out = {}
    for law in ('pid', 'dic'):
        for coupled in (True, False):
            e = flywheel.make_experiment(law, 'circle', coupled, settle_time=0.0)
            out[e.name] = dataclasses.replace(e, stop_after=SECONDS)
    return out


def evaluate(experiment, recording):
    """Run in the worker: the flywheel study's metrics."""
    return flywheel.evaluate(experiment, recording)


def row(experiment, evaluation):
    """Return the table line of a run: every number of its evaluation."""
    out = {'name': experiment.name}
    for signal, stats in evaluation.signals.items():
        out.update({f'{signal}_{k}': v for k, v in stats.to_dict().items()
                    if isinstance(v, float)})
    return out


def traces(experiment, recording, evaluation):
    """Figure data: the first joint's positions (resume must restore it)."""
    return {experiment.name: recording.position[:, 0].copy()}


def tables(rows, run):
    """One markdown line per run and the rows as the JSON document."""
    return StudyTables(markdown=[f'- {r["name"]}' for r in rows], document={'rows': rows},
                       csv_rows=rows)


def figures(rows, traces, output_dir):
    """No figures; the traces are checked by the tests instead."""
    figures.last_traces = dict(traces)
    return []


def bars_figure(values, path):
    """Draw bars: a figure job (:func:`~flexarm_control.experiments.study.draw_figures`)."""
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    fig, ax = headless_pyplot().subplots(figsize=(3, 2))
    ax.bar(range(len(values)), values)
    ax.set_title(f'{len(values)} bars')
    return save_figure(fig, path, dpi=60)


def broken_figure(path):
    """Fail as a figure job whose data lacks a run does."""
    raise KeyError('no run flywheel-pid-circle-coupled')
