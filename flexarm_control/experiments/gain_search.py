"""
Multi-objective gain search with Optuna: tracking error against chattering, per law.

``flexarm tune flywheel --search optuna --laws pid dic --trials N [--seed S]
[--objectives rms,chattering] --output DIR`` searches each law's gains on the flywheel
study's hardest case (circle, spring attached): every gain of :data:`SEARCH_SPACE` is the
committed one (``config/flywheel_<law>.yaml``) times a factor in [1/4, 4] (log-uniform, the
same factor on both joints, so their per-inertia scaling is kept). An Optuna study in the
client asks the trials, in batches of one per worker; each is a plain-loop task on the
cluster (the plain loop equals lockstep); the batch is told back in trial order, so the same
seed and worker count give the same front. A trial whose gains a law refuses (a stability
condition, a limit) is told as failed, not run.

Written under ``DIR`` only: ``pareto_<law>.csv`` (every trial, its factors and objectives,
``on_front``; the committed gains as their own row) and ``pareto_<law>.png`` (the trials,
the Pareto front and the committed gains; the paper publishes no gains for this rig).
``--apply INDEX`` writes front point INDEX (in ``pareto_<law>.csv``'s ``front_index``
order, lowest first objective first) into ``config/flywheel_<law>.yaml``.
"""

import csv
import dataclasses
import math
import os

import yaml

from flexarm_control.experiments import flywheel, runner
from flexarm_control.experiments.execution import run_many

#: The gains searched per law (each scaled by one factor on both joints).
SEARCH_SPACE = {
    'pid': ('position_kp', 'position_kd', 'velocity_kp', 'velocity_ki'),
    'tarokh': ('lam', 'k', 'p', 'q'),
    'dic': ('c', 'l', 'k', 'h'),
    'ddic': ('c', 'ke', 'k'),
}
OBJECTIVES = ('rms', 'max', 'chattering')
FACTOR_RANGE = (0.25, 4.0)
CASE = ('circle', True)  # the flywheel study's Table IV case


def base_experiment(law):
    """Return the experiment every trial of ``law`` varies."""
    return flywheel.make_experiment(law, *CASE, settle_time=0.5)


def committed_gains(law):
    """Return ``{node: {gain: value}}`` of the committed configuration."""
    parameters = runner.resolved_parameters(base_experiment(law))
    return {node: dict(p['gains']) for node, p in parameters.items()
            if node != runner.SIMULATOR_NODE}


def trial_experiment(law, factors, name, stop_after=None):
    """Return the base experiment, each searched gain scaled by its factor on both joints."""
    base = dataclasses.replace(base_experiment(law), stop_after=stop_after)
    overrides = list(base.controller_overrides)
    for node, gains in committed_gains(law).items():
        for gain, factor in factors.items():
            overrides.append((node, f'gains.{gain}', float(gains[gain]) * float(factor)))
    return dataclasses.replace(base, name=name, controller_overrides=tuple(overrides))


def refusal(experiment):
    """Return why the laws refuse the experiment's gains (None: they take them)."""
    parameters = runner.resolved_parameters(experiment)
    plant = parameters[runner.SIMULATOR_NODE]
    try:
        probe, ts = runner.build_plant(plant)
        runner.controller_laws(parameters, tuple(probe.joint_names), ts)
    except ValueError as exc:
        return ' '.join(str(exc).split())
    return None


def objectives_of(experiment, recording):
    """Return the run's objective values (computed in the worker)."""
    result = flywheel.evaluate(experiment, recording)
    path = result.signals['path']
    chattering = sum(result.chattering[j] for j in flywheel.JOINT_NAMES) / 2.0
    return {'rms': float(path.rms), 'max': float(path.max), 'chattering': float(chattering)}


@dataclasses.dataclass
class Trial:
    """One evaluated point: its factors, objective values (or why it was refused)."""

    number: int
    factors: dict
    values: dict = None
    refused: str = None
    on_front: bool = False
    front_index: int = None


def search(law, trials, objectives=('rms', 'chattering'), seed=0, cluster='local',
           progress=None, stop_after=None):
    """
    Run the search for one law; return the trials and the committed point.

    ``stop_after``: simulated seconds of each run (default the whole case; tests shorten
    it).

    Returns
    -------
    trials : list of Trial
        In trial order; ``on_front`` marks the Pareto front (of the finished trials).
    committed : Trial
        The committed gains (every factor 1), evaluated the same way.

    """
    import optuna
    from optuna.distributions import FloatDistribution
    from optuna.trial import TrialState
    from flexarm_control.cluster import open_client
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    unknown = [o for o in objectives if o not in OBJECTIVES]
    if unknown or not objectives:
        raise ValueError(f'objectives: {unknown or "none"}; choose from {", ".join(OBJECTIVES)}')
    space = {g: FloatDistribution(*FACTOR_RANGE, log=True) for g in SEARCH_SPACE[law]}
    study = optuna.create_study(directions=['minimize'] * len(objectives),
                                sampler=optuna.samplers.TPESampler(seed=seed))
    out = []
    with open_client(cluster) as client:
        batch = max(1, sum(client.nthreads().values()))
        committed = Trial(-1, {g: 1.0 for g in space})
        _evaluate([(committed, trial_experiment(law, committed.factors, f'{law}-committed',
                                                stop_after))], client, objectives)
        while len(out) < trials:
            asked = [study.ask(space) for _ in range(min(batch, trials - len(out)))]
            points = []
            for trial in asked:
                point = Trial(trial.number, dict(trial.params))
                experiment = trial_experiment(law, point.factors, f'{law}-trial{trial.number}',
                                              stop_after)
                point.refused = refusal(experiment)
                points.append((point, trial, experiment))
            _evaluate([(p, e) for p, _, e in points if p.refused is None], client, objectives)
            for point, trial, _ in points:  # told in trial order: deterministic
                if point.values is None:
                    study.tell(trial, state=TrialState.FAIL)
                else:
                    study.tell(trial, [point.values[o] for o in objectives])
                out.append(point)
            if progress:
                progress(f'{law}: {len(out)}/{trials} trials')
    front = sorted((t for t in out if t.values is not None and _on_front(t, out, objectives)),
                   key=lambda t: [t.values[o] for o in objectives])
    for index, trial in enumerate(front):
        trial.on_front, trial.front_index = True, index
    return out, committed


def _evaluate(pairs, client, objectives):
    if not pairs:
        return
    by_name = {e.name: p for p, e in pairs}

    def keep(experiment, recording, values):
        by_name[experiment.name].values = values
    failures = run_many([e for _, e in pairs], keep, through_ros=False, cluster=client,
                        progress=None, evaluate=objectives_of, raise_failures=False,
                        keep_recording=False)
    for failure in failures:
        by_name[failure.name].refused = f'run failed: {failure.error}'
    for point in by_name.values():  # a diverged run is no candidate
        if point.values and not all(math.isfinite(point.values[o]) for o in objectives):
            point.values, point.refused = None, 'not finite'


def _on_front(trial, trials, objectives):
    mine = [trial.values[o] for o in objectives]
    for other in trials:
        if other is trial or other.values is None:
            continue
        theirs = [other.values[o] for o in objectives]
        pairs = list(zip(mine, theirs))
        if all(b <= a for a, b in pairs) and any(b < a for a, b in pairs):
            return False
    return True


def write_front(law, trials, committed, objectives, output_dir):
    """Write ``pareto_<law>.csv`` and ``pareto_<law>.png``; return their paths."""
    os.makedirs(output_dir, exist_ok=True)
    gains = SEARCH_SPACE[law]
    csv_path = os.path.join(output_dir, f'pareto_{law}.csv')
    fields = (['trial', 'kind', 'on_front', 'front_index'] + [f'{g}_factor' for g in gains]
              + list(objectives) + ['refused'])
    with open(csv_path, 'w', newline='', encoding='utf-8') as stream:
        writer = csv.DictWriter(stream, fieldnames=fields)
        writer.writeheader()
        for kind, trial in [('committed', committed)] + [('trial', t) for t in trials]:
            row = {'trial': trial.number, 'kind': kind, 'on_front': trial.on_front,
                   'front_index': '' if trial.front_index is None else trial.front_index,
                   'refused': trial.refused or ''}
            row.update({f'{g}_factor': trial.factors[g] for g in gains})
            row.update({o: (trial.values or {}).get(o, '') for o in objectives})
            writer.writerow(row)
    png_path = os.path.join(output_dir, f'pareto_{law}.png')
    _plot(law, trials, committed, objectives, png_path)
    return csv_path, png_path


def _plot(law, trials, committed, objectives, path):
    from flexarm_control.evaluation.report import headless_pyplot, save_figure
    plt = headless_pyplot()
    x, y = objectives[0], objectives[1] if len(objectives) > 1 else objectives[0]
    done = [t for t in trials if t.values is not None]
    front = sorted((t for t in done if t.on_front), key=lambda t: t.values[x])
    fig, ax = plt.subplots(figsize=(5.5, 4.0))
    ax.scatter([t.values[x] for t in done], [t.values[y] for t in done], s=10, c='0.7',
               label=f'trials ({len(done)} run, {len(trials) - len(done)} refused)')
    ax.plot([t.values[x] for t in front], [t.values[y] for t in front], 'o-', ms=4,
            label='Pareto front')
    if committed.values:
        ax.plot(committed.values[x], committed.values[y], '*', ms=12, c='C3',
                label='committed config/ gains')
    units = {'rms': 'path RMS [mm]', 'max': 'path max [mm]',
             'chattering': 'chattering index [N·m]'}
    ax.set_xlabel(units[x])
    ax.set_ylabel(units[y])
    ax.set_xscale('log')
    ax.set_yscale('log')
    ax.set_title(f'{law}: gain search, circle coupled (no published gains)', fontsize=9)
    ax.legend(fontsize=7)
    save_figure(fig, path, dpi=130)


def apply_front_point(law, trials, index):
    """Write front point ``index``'s gains into ``config/flywheel_<law>.yaml``; return it."""
    chosen = [t for t in trials if t.front_index == index]
    if not chosen:
        raise ValueError(f'--apply {index}: the front of {law} has '
                         f'{sum(t.on_front for t in trials)} points (0-based)')
    point = chosen[0]
    path = runner.config_path(flywheel.CONTROLLER_CONFIGS[law])
    with open(path, encoding='utf-8') as stream:
        document = yaml.safe_load(stream)
    for node, gains in committed_gains(law).items():
        for gain, factor in point.factors.items():
            document[node]['ros__parameters']['gains'][gain] = float(gains[gain]) * factor
    header = (f'# {law} for the two-flywheel rig: gains of Pareto front point {index} of '
              f'`flexarm tune flywheel --search optuna` (trial {point.number}; factors '
              + ', '.join(f'{g} x{f:.4g}' for g, f in point.factors.items()) + ').\n')
    with open(path, 'w', encoding='utf-8') as stream:
        stream.write(header)
        yaml.safe_dump(document, stream, sort_keys=False)
    return path
