"""
Measure how much each golden number of ``study_baseline.json`` moves with the machine.

``study_baseline.json`` holds what the evaluator gave for five plain-loop runs before the
evaluation pipeline was unified (commit 4042aab, on a CPU where numpy dispatches AVX-512).
Such a number is only as machine-independent as the computation behind it. This script
measures that, on the machine it runs on, and writes ``study_sensitivity.json``: for every
number its recorded value, its measured *spread* and the *tolerance* the tests use,
``max(MARGIN * spread, RTOL_FLOOR * |value|)``.

Two spreads are measured, each the largest deviation from the recorded value:

``evaluation``
    The stored samples of the baseline runs (``study_recordings.npz``) evaluated again,
    in this process and in subprocesses with numpy's SIMD dispatch lowered step by step
    (``NPY_DISABLE_CPU_FEATURES``, each dispatch target found above the build's baseline).
    ``test_study_numbers.py`` compares the pipeline with the old one on these samples.
``simulation``
    Fresh plain-loop runs with the dispatch lowered the same way, with the initial
    joint positions moved by +-1 ulp at unit scale (``np.spacing(max(|q0|, 1))``: a
    last-bit difference anywhere in the state), and with the linear plants' matrix
    products summed by numpy's BLAS instead of the compiled kernel's index order (what
    another BLAS or CPU does to every sample, not only the first). The fresh-run
    regression test uses these.

Usage, from the repository root in the environment (``source scripts/setup_env.sh``)::

    python test/data/measure_study_sensitivity.py                 # spreads only
    python test/data/measure_study_sensitivity.py --record-samples

``--record-samples`` first (re)writes ``study_recordings.npz`` from fresh runs, and only if
every number of those runs equals the baseline to 1e-12 (a machine that reproduces it; the
AVX-512 machine that made the baseline does). About a minute on 2 cores.
"""

import argparse
import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from project_bags import write_project_bag  # noqa: E402
from study_recordings import load_recordings, save_recordings  # noqa: E402

from flexarm_control.evaluation.metrics import EvaluationResult  # noqa: E402
from flexarm_control.evaluation.pipeline import evaluate_bag  # noqa: E402
from flexarm_control.evaluation.recording import read_recording  # noqa: E402
from flexarm_control.experiments import get_experiment, study_module  # noqa: E402
from flexarm_control.experiments.runner import (  # noqa: E402
    build_plant, initial_position, reference_trajectory, resolved_parameters, run_plain_loop,
    SIMULATOR_NODE)
from flexarm_control.provenance import provenance, simd_dispatch  # noqa: E402

BASELINE = HERE / 'study_baseline.json'
RECORDINGS = HERE / 'study_recordings.npz'
SENSITIVITY = HERE / 'study_sensitivity.json'
MARGIN = 10.0
RTOL_FLOOR = 1e-12
STORAGES = ('mcap', 'sqlite3')
KINEMATICS = ('scara', 'none')


def baseline():
    """Return ``{experiment: {entry: numbers}}`` of ``study_baseline.json``."""
    with open(BASELINE, encoding='utf-8') as stream:
        return json.load(stream)['experiments']


def plain(value):
    """Return a JSON-like copy of a study result (as the baseline was written)."""
    if isinstance(value, EvaluationResult):
        return {'signals': {n: s.to_dict() for n, s in value.signals.items()},
                'chattering': {n: float(v) for n, v in value.chattering.items()},
                'chattering_unit': value.chattering_unit,
                'chattering_cutoff_hz': value.chattering_cutoff_hz,
                'samples': value.samples}
    if isinstance(value, dict):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return None if math.isnan(value) else float(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def flatten(value, prefix=''):
    """Return ``{'a/b[0]/c': float}`` of every float in a nested result (bools excluded)."""
    out = {}
    if isinstance(value, dict):
        for key, item in value.items():
            out.update(flatten(item, f'{prefix}/{key}' if prefix else str(key)))
    elif isinstance(value, list):
        for index, item in enumerate(value):
            out.update(flatten(item, f'{prefix}[{index}]'))
    elif isinstance(value, float) and not isinstance(value, bool):
        out[prefix] = value
    return out


def evaluation_entries(name, recording, folder):
    """Return every baseline entry of one run: the study's metrics, bags read back, evaluate."""
    experiment = get_experiment(name)
    study = study_module(experiment.study)
    entries = {'plain': plain(study.evaluate(experiment, recording))}
    for storage in STORAGES:
        bag = write_project_bag(Path(folder) / f'{name}-{storage}', recording, storage)
        entries[f'bag_{storage}'] = plain(study.evaluate(experiment, read_recording(bag)))
        for kinematics in KINEMATICS:
            try:
                value = plain(evaluate_bag(bag, kinematics=kinematics).result)
            except ValueError as exc:  # one joint: no scara model (recorded so)
                value = {'error': f'{type(exc).__name__}: {exc}'}
            entries[f'evaluate_{storage}_{kinematics}'] = value
    return entries


def perturbed(experiment, sign):
    """Return the experiment with its initial joint positions moved by ``sign`` ulp."""
    plant_parameters = resolved_parameters(experiment)[SIMULATOR_NODE]
    probe, ts = build_plant(plant_parameters)
    q0 = np.array(initial_position(experiment, reference_trajectory(experiment, ts),
                                   probe.joint_names))
    q0 = q0 + sign * np.spacing(np.maximum(np.abs(q0), 1.0))
    return dataclasses.replace(experiment, initial_position=tuple(q0.tolist()))


def simulation_entry(experiment):
    """Return the study's metrics of a fresh plain-loop run."""
    return plain(study_module(experiment.study).evaluate(experiment,
                                                         run_plain_loop(experiment)))


def blas_order_zoh_step(ad, bd, ed, x, u1, u2, outputs):
    """Return :func:`flexarm_plants.kernels.linear_zoh_step`'s result, summed by BLAS."""
    state = ad @ x + bd @ np.array((u1, u2)) + ed
    return state, outputs @ state


def blas_order_entry(experiment):
    """Return a fresh run's metrics with the linear plants' products summed by BLAS."""
    from flexarm_plants import cmm_axis
    kernel = cmm_axis.linear_zoh_step
    cmm_axis.linear_zoh_step = blas_order_zoh_step
    try:
        return simulation_entry(experiment)
    finally:
        cmm_axis.linear_zoh_step = kernel


def worker(path, ulp):
    """Measure under this process's dispatch: stored samples evaluated, fresh runs."""
    out = {'simd': simd_dispatch(), 'evaluation': {}, 'simulation': {}}
    recordings = load_recordings(RECORDINGS)
    with tempfile.TemporaryDirectory() as folder:
        for name in sorted(baseline()):
            out['evaluation'][name] = evaluation_entries(name, recordings[name], folder)
            experiment = get_experiment(name)
            out['simulation'][name] = {'dispatch': simulation_entry(experiment)}
            if ulp:
                for sign in (+1, -1):
                    out['simulation'][name][f'ulp{sign:+d}'] = simulation_entry(
                        perturbed(experiment, sign))
                out['simulation'][name]['blas'] = blas_order_entry(experiment)
            print(f'  {name} done', flush=True)
    with open(path, 'w', encoding='utf-8') as stream:
        json.dump(out, stream)


def dispatch_variants():
    """Return the NPY_DISABLE_CPU_FEATURES values lowering dispatch one target at a time."""
    found = simd_dispatch()['found']
    # Highest first: disabling a target disables those above it too (numpy requires it).
    return [' '.join(found[i:]) for i in range(len(found) - 1, -1, -1)]


def record_samples():
    """Rewrite study_recordings.npz from fresh runs that reproduce the baseline."""
    expected = baseline()
    recordings = {}
    with tempfile.TemporaryDirectory() as folder:
        for name in sorted(expected):
            recording = run_plain_loop(get_experiment(name))
            got = evaluation_entries(name, recording, folder)
            for entry, numbers in expected[name].items():
                a, e = flatten(got[entry]), flatten(numbers)
                bad = [k for k in e if not math.isclose(a[k], e[k], rel_tol=1e-12,
                                                        abs_tol=1e-300)]
                if set(a) != set(e) or bad:
                    sys.exit(f'{name} {entry}: this machine does not reproduce the baseline '
                             f'({bad[:3]}); the stored samples stay as they are')
            recordings[name] = recording
    save_recordings(RECORDINGS, recordings)
    print(f'wrote {RECORDINGS} ({RECORDINGS.stat().st_size / 1e6:.1f} MB)')


def spreads(expected, variants):
    """Return ``{path: largest |variant - expected|}`` over the variants' results."""
    reference = flatten(expected)
    out = {}
    for variant in variants:
        got = flatten(variant)
        if set(got) != set(reference):
            raise SystemExit('a variant gave other numbers than the baseline has: '
                             f'{sorted(set(got) ^ set(reference))[:5]}')
        for key, value in reference.items():
            out[key] = max(out.get(key, 0.0), abs(got[key] - value))
    return out


def stated(expected, spread):
    """Return ``{path: {value, spread, tolerance}}``."""
    return {key: {'value': value, 'spread': spread[key],
                  'tolerance': max(MARGIN * spread[key], RTOL_FLOOR * abs(value))}
            for key, value in flatten(expected).items()}


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--record-samples', action='store_true',
                        help='rewrite study_recordings.npz first (needs a machine that '
                             'reproduces the baseline)')
    parser.add_argument('--worker', metavar='JSON', help=argparse.SUPPRESS)
    parser.add_argument('--ulp', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.ulp)
        return 0
    if args.record_samples:
        record_samples()
    runs = []
    with tempfile.TemporaryDirectory() as folder:
        for index, disabled in enumerate([''] + dispatch_variants()):
            env = dict(os.environ)
            env.pop('NPY_DISABLE_CPU_FEATURES', None)
            if disabled:
                env['NPY_DISABLE_CPU_FEATURES'] = disabled
            path = os.path.join(folder, f'variant{index}.json')
            print(f'dispatch with {disabled or "nothing"} disabled', flush=True)
            subprocess.run([sys.executable, __file__, '--worker', path] +
                           (['--ulp'] if index == 0 else []), env=env, check=True)
            with open(path, encoding='utf-8') as stream:
                runs.append((disabled, json.load(stream)))
    expected = baseline()
    document = {
        'generated_by': 'test/data/measure_study_sensitivity.py',
        'tolerance': f'max({MARGIN:g} * spread, {RTOL_FLOOR:g} * |value|)',
        'measured_on': provenance(),
        'variants': {
            'evaluation': [f'stored samples, NPY_DISABLE_CPU_FEATURES={d!r} (found: '
                           f'{r["simd"]["found"]})' for d, r in runs],
            'simulation': [f'fresh run, NPY_DISABLE_CPU_FEATURES={d!r}' for d, _ in runs]
            + ['fresh run, initial joint positions +1 ulp', 'the same, -1 ulp',
               "fresh run, the linear plants' matrix products summed by BLAS"]},
        'experiments': {}}
    for name in sorted(expected):
        evaluation = {}
        for entry, numbers in expected[name].items():
            evaluation[entry] = stated(numbers, spreads(
                numbers, [r['evaluation'][name][entry] for _, r in runs]))
        sims = [r['simulation'][name]['dispatch'] for _, r in runs]
        sims += [runs[0][1]['simulation'][name][key] for key in ('ulp+1', 'ulp-1', 'blas')]
        simulation = stated(expected[name]['plain'], spreads(expected[name]['plain'], sims))
        document['experiments'][name] = {'evaluation': evaluation, 'simulation': simulation}
        relative = max(s['spread'] / max(abs(s['value']), 1e-300)
                       for s in simulation.values())
        print(f'{name}: largest relative simulation spread {relative:.2e}')
    with open(SENSITIVITY, 'w', encoding='utf-8') as stream:
        json.dump(document, stream, indent=1)
        stream.write('\n')
    print(f'wrote {SENSITIVITY}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
