"""
The pre-optimisation plain loop and plants, run from git history in a child process.

:data:`BASELINE_COMMIT` is the last commit before the plain-loop speed work (7bb8212, "Plain
loop speed: Plant base class ..."): its loop (with the computation-delay schedule) and its
three plant models are the baseline the optimised ones must equal bit for bit and the
baseline of ``benchmarks/plain_loop_throughput.py``. Instead of a copy of that code in the
tree, :func:`baseline_tree` checks the commit out into a temporary ``git worktree`` and
:class:`BaselineProcess` runs it in a child Python whose path starts at that tree, so the
old and the new modules never share one interpreter; the child answers requests one per
line on stdin (the loop of an experiment, or a plant stepped with given commands) with the
records in an ``.npz`` file and the CPU time it took.

Where git or the commit is not available (a source tarball, a shallow clone),
:class:`BaselineUnavailable` says why.
"""

from contextlib import contextmanager
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

#: The commit before the plain-loop optimisation (7bb8212's parent).
BASELINE_COMMIT = 'ba0dc045e7b0823bb71f7b86155f2c6a76347748'
REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Fields of a Recording the loop comparison reads.
LOOP_FIELDS = ('times', 'position', 'velocity', 'effort', 'command', 'applied_command',
               'true_position', 'true_velocity', 'true_effort', 'coupling_torque')
#: plant name -> (module, model class, parameter class), as at the baseline commit.
PLANT_CLASSES = {
    'flywheel_rig': ('flexarm_plants.flywheel_rig', 'FlywheelRig', 'FlywheelRigParams'),
    'flexible_arm': ('flexarm_plants.flexible_arm', 'FlexibleArm', 'FlexibleArmParams'),
    'cmm': ('flexarm_plants.cmm_axis', 'CmmAxes', 'CmmAxesParams'),
}
_REPLY = 'baseline-reply '


class BaselineUnavailable(RuntimeError):
    """The baseline commit cannot be checked out (no git, no history, no such commit)."""


def _git(*args, cwd=REPO):
    return subprocess.run(['git', *args], cwd=cwd, capture_output=True, text=True)


@contextmanager
def baseline_tree(commit=BASELINE_COMMIT):
    """
    Check ``commit`` out into a temporary git worktree; remove it on exit.

    Yields
    ------
    str
        The worktree's path.

    Raises
    ------
    BaselineUnavailable
        If git, the repository's history or the commit is missing.

    """
    if shutil.which('git') is None:
        raise BaselineUnavailable('git is not installed')
    found = _git('rev-parse', '--verify', '--quiet', f'{commit}^{{commit}}')
    if found.returncode != 0:
        raise BaselineUnavailable(f'commit {commit[:12]} is not in the git history of '
                                  f'{REPO} (not a git checkout, or a shallow clone)')
    parent = tempfile.mkdtemp(prefix='flexarm-baseline-')
    tree = os.path.join(parent, 'tree')
    added = _git('worktree', 'add', '--detach', tree, commit)
    if added.returncode != 0:
        shutil.rmtree(parent, ignore_errors=True)
        raise BaselineUnavailable(f'git worktree add failed: {added.stderr.strip()}')
    try:
        yield tree
    finally:
        _git('worktree', 'remove', '--force', tree)
        shutil.rmtree(parent, ignore_errors=True)
        _git('worktree', 'prune')


class BaselineProcess:
    """
    A child Python running the baseline tree's modules, answering one request at a time.

    Parameters
    ----------
    tree : str
        The baseline source tree (from :func:`baseline_tree`).

    """

    def __init__(self, tree):
        self._tree = tree
        self._out = tempfile.mkdtemp(prefix='flexarm-baseline-out-')
        env = dict(os.environ, PYTHONPATH=os.pathsep.join(
            [tree] + [p for p in os.environ.get('PYTHONPATH', '').split(os.pathsep) if p]))
        self._child = subprocess.Popen(
            [sys.executable, os.path.abspath(__file__), '--serve', tree],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env, cwd=tree)
        self._count = 0

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """End the child and remove its files."""
        if self._child.poll() is None:
            self._child.stdin.close()
            try:
                self._child.wait(30)
            except subprocess.TimeoutExpired:
                self._child.kill()
                self._child.wait()
        shutil.rmtree(self._out, ignore_errors=True)

    def _ask(self, request):
        self._count += 1
        request['out'] = os.path.join(self._out, f'{self._count}.npz')
        self._child.stdin.write(json.dumps(request) + '\n')
        self._child.stdin.flush()
        for line in self._child.stdout:
            if line.startswith(_REPLY):
                reply = json.loads(line[len(_REPLY):])
                break
        else:
            raise RuntimeError(f'the baseline process ended (exit {self._child.wait()})')
        if 'error' in reply:
            raise RuntimeError(f'baseline: {reply["error"]}')
        with np.load(request['out']) as data:
            arrays = {k: data[k] for k in data.files}
        os.remove(request['out'])
        return reply, arrays

    def loop(self, experiment, command_delay_samples=0):
        """
        Run the baseline plain loop of an experiment (by name).

        Returns
        -------
        dict
            ``cpu_s`` (the loop's CPU time in the child), ``joint_names``,
            ``truth_names`` and each of :data:`LOOP_FIELDS` as an array (None where the
            recording has none).

        """
        reply, arrays = self._ask({'kind': 'loop', 'experiment': experiment,
                                   'delay': int(command_delay_samples)})
        reply.update({f: arrays.get(f) for f in LOOP_FIELDS})
        return reply

    def plant(self, plant, options, sample_time, args, commands):
        """
        Step a baseline plant with ``commands``, recording measure() and truth() before each.

        Parameters
        ----------
        plant : str
            A key of :data:`PLANT_CLASSES`.
        options : dict
            Parameter fields to set (the rest default).
        sample_time : float
            The plant's sample time, s.
        args : list
            The constructor's further positional arguments (initial state).
        commands : array_like (steps, joints)
            One command per step.

        Returns
        -------
        dict
            ``measure_<field>`` / ``truth_<field>`` arrays (steps, ...) for the fields
            present, ``truth_names`` and the final ``time``.

        """
        commands_file = os.path.join(self._out, 'commands.npy')
        np.save(commands_file, np.asarray(commands, dtype=float))
        reply, arrays = self._ask({'kind': 'plant', 'plant': plant, 'options': options,
                                   'sample_time': sample_time, 'args': args,
                                   'commands': commands_file})
        reply.update(arrays)
        return reply


# ------------------------------------------------------------ the child (old modules)
def _serve(tree):
    """Answer requests on stdin with the modules of ``tree`` (run in the child only)."""
    import importlib

    import flexarm_control
    import flexarm_plants
    for package in (flexarm_control, flexarm_plants):
        if not os.path.abspath(package.__file__).startswith(os.path.abspath(tree) + os.sep):
            raise SystemExit(f'baseline child: {package.__name__} comes from '
                             f'{package.__file__}, not from {tree}')
    from flexarm_control.experiments import get_experiment, runner

    def run_loop(request):
        experiment = get_experiment(request['experiment'])
        t0 = time.process_time()
        recording = runner.run_plain_loop(experiment,
                                          command_delay_samples=request['delay'])
        cpu = time.process_time() - t0
        arrays = {f: np.asarray(getattr(recording, f)) for f in LOOP_FIELDS
                  if getattr(recording, f) is not None}
        return {'cpu_s': cpu, 'joint_names': list(recording.joint_names),
                'truth_names': (None if recording.truth_names is None
                                else list(recording.truth_names))}, arrays

    def step_plant(request):
        module, model, params = PLANT_CLASSES[request['plant']]
        module = importlib.import_module(module)
        plant = getattr(module, model)(getattr(module, params)(**request['options']),
                                       request['sample_time'], *request['args'])
        records, names = {}, None
        for command in np.load(request['commands']):
            m, t = plant.measure(), plant.truth()
            names = list(t.names)
            for prefix, record, fields in (
                    ('measure', m, ('position', 'velocity', 'effort', 'coupling_torque')),
                    ('truth', t, ('position', 'velocity', 'effort'))):
                for field in fields:
                    value = getattr(record, field)
                    if value is not None:
                        records.setdefault(f'{prefix}_{field}', []).append(np.array(value))
            plant.step(command)
        arrays = {k: np.array(v) for k, v in records.items()}
        return {'truth_names': names, 'time': plant.time}, arrays

    handlers = {'loop': run_loop, 'plant': step_plant}
    for line in sys.stdin:
        request = json.loads(line)
        try:
            reply, arrays = handlers[request['kind']](request)
        except Exception as exc:  # reported to the parent, which raises it
            reply, arrays = {'error': f'{type(exc).__name__}: {exc}'}, {}
        np.savez(request['out'], **arrays)
        print(_REPLY + json.dumps(reply), flush=True)


if __name__ == '__main__':
    if len(sys.argv) == 3 and sys.argv[1] == '--serve':
        # This file's folder is sys.path[0]; the baseline packages come from the tree.
        sys.path.insert(1, sys.argv[2])
        _serve(sys.argv[2])
    else:
        raise SystemExit('usage: the benchmarks and tests start this module with --serve')
