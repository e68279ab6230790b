"""
Stored plain-loop runs: the samples behind ``data/study_baseline.json``.

A golden number of a simulated run depends on the CPU it was made on (numpy's SIMD kernels
round transcendental functions differently in the last bit, and a Coulomb-friction plant
turns one ulp into 1e-3). A test that checks two *evaluation* paths against each other
therefore feeds them the samples that produced the baseline, stored here, not a fresh run:
``data/study_recordings.npz`` holds, per experiment, every array of its
:class:`~flexarm_control.evaluation.recording.Recording` and its reference trajectory.
"""

import json

import numpy as np

from flexarm_control.evaluation.recording import Recording
from flexarm_control.trajectories.sampled import SampledTrajectory

ARRAYS = ('times', 'position', 'velocity', 'effort', 'command', 'true_position',
          'true_velocity', 'true_effort', 'coupling_torque', 'applied_command',
          'command_schedule')
REFERENCE_ARRAYS = ('times', 'positions', 'velocities', 'accelerations')


def save_recordings(path, recordings):
    """Write ``{experiment name: Recording}`` to one compressed ``.npz`` file."""
    arrays = {}
    meta = {}
    for name, rec in recordings.items():
        meta[name] = {'joint_names': list(rec.joint_names),
                      'truth_names': None if rec.truth_names is None else list(rec.truth_names),
                      'reference_start': rec.reference_start,
                      'reference_joint_names': (None if rec.reference is None
                                                else list(rec.reference.joint_names))}
        for key in ARRAYS:
            value = getattr(rec, key)
            if value is not None:
                arrays[f'{name}/{key}'] = np.asarray(value)
        if rec.reference is not None:
            for key in REFERENCE_ARRAYS:
                arrays[f'{name}/reference/{key}'] = np.asarray(getattr(rec.reference, key))
    arrays['meta'] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    np.savez_compressed(path, **arrays)


def load_recordings(path):
    """Read the file :func:`save_recordings` wrote back into ``{name: Recording}``."""
    with np.load(path) as data:
        meta = json.loads(bytes(data['meta']).decode())
        out = {}
        for name, info in meta.items():
            fields = {key: data[f'{name}/{key}'] for key in ARRAYS
                      if f'{name}/{key}' in data.files}
            reference = None
            if info['reference_joint_names'] is not None:
                reference = SampledTrajectory(
                    info['reference_joint_names'],
                    *(data[f'{name}/reference/{key}'] for key in REFERENCE_ARRAYS))
            out[name] = Recording(
                joint_names=tuple(info['joint_names']), reference=reference,
                reference_start=info['reference_start'],
                truth_names=(None if info['truth_names'] is None
                             else tuple(info['truth_names'])), **fields)
    return out
