"""
Start-up cost: the nodes and the command line do not import what only figures and metrics need.

Every ROS run starts its node processes afresh, and `flexarm --help` is a user's first
command. scipy.signal alone took 3 s to import on the project's machine (it loads
scipy.stats), matplotlib 1 s, scipy.spatial and scipy.optimize 2 s each: the recorder
paid 4.8 s before its first message when the evaluation package loaded them at import.
These tests fail when any of them comes back into a node's or the parser's import.
"""

import os
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: Modules a process pays seconds for, needed only to score, plot, design or simulate 3-D.
HEAVY = ('scipy.signal', 'scipy.stats', 'scipy.spatial', 'scipy.linalg', 'scipy.optimize',
         'matplotlib', 'mujoco', 'distributed', 'optuna')


def node_modules():
    """Return the modules of the console scripts (setup.py): what `ros2 run` starts."""
    with open(os.path.join(ROOT, 'setup.py'), encoding='utf-8') as f:
        text = f.read()
    lines = [line.strip().strip("',") for line in text.splitlines() if ' = flexarm' in line]
    return sorted({line.split('=')[1].strip().split(':')[0] for line in lines})


def heavy_after(statement):
    """Run ``statement`` in a fresh interpreter; return the heavy modules then loaded."""
    code = (f'import sys\n{statement}\n'
            f'print(" ".join(m for m in {HEAVY!r} if m in sys.modules))')
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get('PYTHONPATH', ''))
    done = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout.split()


def test_the_console_scripts_are_found():
    modules = node_modules()
    assert 'flexarm_control.nodes.bag_recorder' in modules
    assert 'flexarm_plants.nodes.plant_simulator' in modules
    assert 'flexarm_control.cli' in modules
    assert len(modules) >= 10


def test_no_node_module_imports_a_heavy_library():
    pytest.importorskip('rclpy')
    modules = node_modules()
    if not heavy_after('\n'.join(f'import {m}' for m in modules)):
        return
    offenders = {m: heavy_after(f'import {m}') for m in modules}
    assert not {m: h for m, h in offenders.items() if h}, offenders


def test_the_command_line_parser_imports_no_heavy_library():
    # `flexarm --help` builds every subcommand's parser.
    assert heavy_after('from flexarm_control.cli import build_parser\nbuild_parser()') == []


def test_a_chattering_index_needs_no_scipy_signal():
    # Its filter is designed and run by evaluation.highpass: every study worker paid
    # scipy.signal's 0.9 s import before its first evaluation.
    from flexarm_control.evaluation import highpass
    if highpass.BACKEND != 'compiled':
        pytest.skip('the filter extension is not built: scipy.signal runs the recursion')
    loaded = heavy_after('import math\nimport numpy as np\n'
                         'from flexarm_control.evaluation import chattering_index\n'
                         'assert math.isfinite(chattering_index(np.sin(np.arange(500.0)), '
                         '0.001))')
    assert 'scipy.signal' not in loaded and 'scipy.stats' not in loaded, loaded


def test_the_evaluation_package_still_offers_every_name():
    import flexarm_control.evaluation as evaluation
    for name in evaluation.__all__:
        assert getattr(evaluation, name) is not None, name
        assert name in dir(evaluation)
    with pytest.raises(AttributeError, match='no attribute'):
        evaluation.not_a_name  # noqa: B018 - the lookup itself is the test
