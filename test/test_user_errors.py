"""
Every mistake a user makes at the edges, as a user makes it: one line, the exit code.

One table per surface: the node executables (``python -m``, as ``ros2 run`` starts them:
params files, shapes, paths) and the ``flexarm`` command (outputs, bags). Each case asserts
the exit code, exactly one line of output that names the file or parameter and says what
is wrong, and no traceback.
"""

from concurrent.futures import ThreadPoolExecutor
import os
import shutil
import subprocess
import sys

import bag_fixtures as bf
import pytest
import yaml

from conftest import unique_domain_id
from flexarm_control.cli import main

CONTROLLER = 'flexarm_control.nodes.joint_controller'
RECORDER = 'flexarm_control.nodes.bag_recorder'
SIMULATOR = 'flexarm_plants.nodes.plant_simulator'
ROOT = os.geteuid() == 0  # permissions do not stop root


def _params(body):
    return '/**:\n  ros__parameters:\n' + ''.join(f'    {line}\n' for line in body)


# id: (module, arguments after --ros-args ({d}: a scratch folder), files to write
#      {name: text or bytes or None (a folder)}, exit code, what the one line says)
NODE_CASES = {
    'params file missing': (CONTROLLER, ['--params-file', '{d}/none.yaml'], {}, 2,
                            ['params file', 'none.yaml: does not exist']),
    'params file invalid YAML': (CONTROLLER, ['--params-file', '{d}/bad.yaml'],
                                 {'bad.yaml': 'a: [1, 2\n b: }\n'}, 2,
                                 ['bad.yaml: invalid YAML at line 2']),
    'params file is a folder': (CONTROLLER, ['--params-file', '{d}/folder'], {'folder': None},
                                2, ['params file', 'folder: is a folder, not a file']),
    'params file binary': (CONTROLLER, ['--params-file', '{d}/bin.yaml'],
                           {'bin.yaml': b'\x00\xff\xfe\x01'}, 2,
                           ['bin.yaml: not a text file']),
    'params file not a parameter file': (CONTROLLER, ['--params-file', '{d}/five.yaml'],
                                         {'five.yaml': '5\n'}, 2,
                                         ['five.yaml', 'not a map of node names']),
    'params file list mixing types': (
        CONTROLLER, ['--params-file', '{d}/mixed.yaml'],
        {'mixed.yaml': _params(['initial: [1, 2.5]'])}, 2,
        ['mixed.yaml', 'parameter initial mixes integers and floats']),
    'scalar where a map of gains belongs': (
        CONTROLLER, ['--params-file', '{d}/gains.yaml'],
        {'gains.yaml': _params(['gains: 5.0'])}, 2,
        ['gains.yaml: parameter gains is a group', 'position_kp', 'not 5.0']),
    'list where a scalar belongs': (
        CONTROLLER, ['--params-file', '{d}/ts.yaml'],
        {'ts.yaml': _params(['sample_time: [0.001, 0.002]'])}, 2,
        ['ts.yaml: parameter sample_time must be a number (got a list']),
    'map where a scalar belongs': (
        CONTROLLER, ['--params-file', '{d}/map.yaml'],
        {'map.yaml': _params(['sample_time: {x: 1.0}'])}, 2,
        ['map.yaml: parameter sample_time is one value, not a map']),
    'value out of range': (CONTROLLER, ['-p', 'gains.position_kp:=-1.0'], {}, 2,
                           ['parameter gains.position_kp must be within [0.0, inf]']),
    'malformed -p': (CONTROLLER, ['-p', 'foo'], {}, 2,
                     ['invalid ROS arguments', "'-p foo'"]),
    'bag_path under a regular file': (RECORDER, ['-p', 'bag_path:={d}/afile/bag'],
                                      {'afile': ''}, 2,
                                      ['parameter bag_path', 'afile is a file, not a folder']),
    'initial_position of another length': (
        SIMULATOR, ['-p', 'initial_position:=[1.0, 2.0, 3.0]'], {}, 2,
        ['parameter initial_position must have 2 values (got 3)']),
}
NODE_CASES['params file invalid YAML, node container'] = (
    'flexarm_control.nodes.node_container', ['--params-file', '{d}/bad.yaml'],
    {'bad.yaml': 'a: [1, 2\n b: }\n'}, 2, ['bad.yaml: invalid YAML at line 2'])
NODE_CASES['malformed -p, node container'] = (
    'flexarm_control.nodes.node_container', ['-p', 'foo'], {}, 2, ['invalid ROS arguments'])
if not ROOT:
    NODE_CASES['params file unreadable'] = (
        CONTROLLER, ['--params-file', '{d}/secret.yaml'],
        {'secret.yaml': _params(['a: 1'])}, 2, ['secret.yaml: permission denied'])
    NODE_CASES['bag_path without permission'] = (
        RECORDER, ['-p', 'bag_path:={d}/locked/bag'], {'locked': None}, 2,
        ['parameter bag_path', 'permission denied'])


def _run_node_case(case_id, root):
    module, args, files, _, _ = NODE_CASES[case_id]
    folder = root / case_id.replace(' ', '_')
    folder.mkdir()
    for name, content in files.items():
        path = folder / name
        if content is None:
            path.mkdir()
        elif isinstance(content, bytes):
            path.write_bytes(content)
        else:
            path.write_text(content)
    if 'unreadable' in case_id:
        (folder / 'secret.yaml').chmod(0)
    if 'permission' in case_id:
        (folder / 'locked').chmod(0o555)
    env = dict(os.environ, ROS_DOMAIN_ID=str(unique_domain_id()),
               RCUTILS_LOGGING_BUFFERED_STREAM='0')
    nodes = ['sim=plant_simulator'] if module.endswith('node_container') else []
    argv = [sys.executable, '-m', module] + nodes + ['--ros-args'] + [
        a.format(d=folder) for a in args]
    proc = subprocess.run(argv, capture_output=True, text=True, timeout=120, env=env)
    return proc.returncode, proc.stdout + proc.stderr


@pytest.fixture(scope='module')
def node_results(tmp_path_factory):
    """Every node case, run two at a time (each is a process start and one line)."""
    root = tmp_path_factory.mktemp('user_errors')
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {case: pool.submit(_run_node_case, case, root) for case in NODE_CASES}
        return {case: future.result() for case, future in futures.items()}


def _one_line(output):
    lines = [line for line in output.splitlines() if line.strip()]
    assert len(lines) == 1, output
    assert 'Traceback' not in output
    return lines[0]


@pytest.mark.parametrize('case', list(NODE_CASES))
def test_node_executable_says_it_in_one_line(case, node_results):
    code, output = node_results[case]
    _, _, _, expected_code, says = NODE_CASES[case]
    line = _one_line(output)
    assert code == expected_code, output
    assert '[FATAL]' in line
    for text in says:
        assert text in line, line
    assert 'parameter parameter' not in line


# -- the flexarm command ------------------------------------------------------------------

@pytest.fixture(scope='module')
def good_bag(tmp_path_factory):
    scenario = bf.setpoint_scenario(samples=40)
    return bf.write_rosbags_bag(tmp_path_factory.mktemp('cli_errors') / 'bag',
                                [scenario.reference, scenario.measured])


def _damaged(bag, folder, change):
    """Copy ``bag`` into ``folder`` with its metadata.yaml changed by ``change``."""
    copy = shutil.copytree(bag, folder / 'bag')
    meta = copy / 'metadata.yaml'
    if isinstance(change, bytes):
        meta.write_bytes(change)
    else:
        doc = yaml.safe_load(meta.read_text())
        doc['rosbag2_bagfile_information'].update(change)
        meta.write_text(yaml.safe_dump(doc))
    return copy


EVALUATE = ['--reference', '/position_setpoints', '--measured', '/joint_states']
EXPERIMENT = 'flywheel-pid-circle-coupled'

# id: (argv builder (tmp folder, good bag) -> argv, exit code, what the one line says,
#      what it must not say)
CLI_CASES = {
    'run --output a regular file': (
        lambda d, bag: ['run', EXPERIMENT, '--plain', '--output', str(d / 'afile')], 2,
        ['output folder', 'afile: is a file, not a folder'], []),
    'run --output under a regular file': (
        lambda d, bag: ['run', EXPERIMENT, '--plain', '--output', str(d / 'afile' / 'x')], 2,
        ['afile is a file, not a folder'], []),
    'run --json in a missing folder': (
        lambda d, bag: ['run', EXPERIMENT, '--plain', '--output', str(d / 'out'), '--json',
                        str(d / 'missing' / 'm.json')], 2,
        ['--json', 'missing does not exist'], []),
    'study --output a regular file': (
        lambda d, bag: ['study', 'flywheel', '--plain', '--output', str(d / 'afile')], 2,
        ['afile: is a file, not a folder'], []),
    'trajectory --output a folder': (
        lambda d, bag: ['trajectory', EXPERIMENT, '--output', str(d)], 2,
        ['--output', 'is a folder, not a file'], []),
    'evaluate --output under a regular file': (
        lambda d, bag: ['evaluate', str(bag), '--output', str(d / 'afile' / 'x')] + EVALUATE,
        2, ['--output', 'afile is a file, not a folder'], ['Not a directory']),
    'evaluate --json a folder': (
        lambda d, bag: ['evaluate', str(bag), '--json', str(d)] + EVALUATE, 2,
        ['--json', 'is a folder, not a file'], ['IsADirectoryError']),
    'evaluate a binary metadata.yaml': (
        lambda d, bag: ['evaluate', str(_damaged(bag, d, b'\x00\xff\xfe' * 9))] + EVALUATE,
        1, ['metadata.yaml is not a text file', 'damaged'], ['UnicodeDecodeError', 'codec']),
    'evaluate metadata with topics of the wrong type': (
        lambda d, bag: ['evaluate', str(_damaged(bag, d, {'topics_with_message_count': 5}))]
        + EVALUATE, 1, ['topics_with_message_count must be a list', 'got 5'],
        ['TypeError', 'not iterable']),
    'evaluate metadata with a text version': (
        lambda d, bag: ['evaluate', str(_damaged(bag, d, {'version': 'abc'}))] + EVALUATE, 1,
        ['version must be an integer', "'abc'"], ['Error']),
    'evaluate metadata listing a number as file': (
        lambda d, bag: ['evaluate', str(_damaged(bag, d, {'relative_file_paths': 7}))]
        + EVALUATE, 1, ['relative_file_paths must be a list of file names'], ['TypeError']),
}


@pytest.mark.parametrize('case', list(CLI_CASES))
def test_flexarm_command_says_it_in_one_line(case, good_bag, tmp_path, capsys):
    build, expected_code, says, never = CLI_CASES[case]
    (tmp_path / 'afile').write_text('')
    code = main(build(tmp_path, good_bag))
    captured = capsys.readouterr()
    line = _one_line(captured.err)
    assert code == expected_code, captured
    assert line.startswith('flexarm: ')
    for text in says:
        assert text in line, line
    for text in never:
        assert text not in line, line
