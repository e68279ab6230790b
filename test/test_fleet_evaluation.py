"""
``flexarm evaluate DIR --recursive``: every bag under a folder, one task each, merged.

A folder as a lab's robots leave it: good bags (a project bag in mcap and in sqlite3, a
bare ``.mcap`` file), bags that cannot be evaluated (random bytes, a broken
``metadata.yaml``, a bag without the reference topic) and entries that are no bags (a text
file, an empty folder). The good ones are scored exactly as one at a time, the others are
one line each, the rest ignored.
"""

import csv
import dataclasses
import json
import os
import shutil

import pytest

import bag_fixtures as bf
from flexarm_control import cli
from flexarm_control.cluster import open_client
from flexarm_control.evaluation.fleet import evaluate_fleet, find_bags, FIELDS
from flexarm_control.evaluation.pipeline import evaluate_bag
from flexarm_control.experiments import get_experiment
from flexarm_control.experiments.runner import run_plain_loop
from project_bags import write_project_bag


@pytest.fixture(scope='module')
def fleet(tmp_path_factory):
    root = tmp_path_factory.mktemp('fleet')
    recording = run_plain_loop(dataclasses.replace(
        get_experiment('flywheel-pid-circle-coupled'), stop_after=0.3))
    write_project_bag(root / 'robot1' / 'run-a', recording, 'mcap')
    write_project_bag(root / 'robot2' / 'run-b', recording, 'sqlite3')
    single = write_project_bag(root / 'scratch', recording, 'mcap')
    mcap = next(single.glob('*.mcap'))
    shutil.move(str(mcap), root / 'robot3.mcap')  # a bare file, no metadata
    shutil.rmtree(single)
    (root / 'robot4').mkdir()
    (root / 'robot4' / 'broken.mcap').write_bytes(os.urandom(4096))
    bad_meta = write_project_bag(root / 'robot5' / 'bad-metadata', recording, 'mcap')
    (bad_meta / 'metadata.yaml').write_bytes(b'\x00\xff not yaml: [')
    bf.write_rosbags_bag(root / 'robot6' / 'no-reference', [bf.Topic(
        '/joint_states', 'sensor_msgs/msg/JointState',
        [(k * 1_000_000, bf.joint_state(k * 1_000_000, ['joint1'], [0.0]))
         for k in range(10)])])
    (root / 'notes.txt').write_text('not a bag')
    (root / 'empty').mkdir()
    return root


GOOD = ('robot1/run-a', 'robot2/run-b', 'robot3.mcap')
BAD = ('robot4/broken.mcap', 'robot5/bad-metadata', 'robot6/no-reference')


def test_find_bags_takes_bag_folders_and_bare_files_only(fleet):
    found = [os.path.relpath(b, fleet) for b in find_bags(str(fleet))]
    assert found == sorted(GOOD + BAD)


def test_each_bag_scores_as_alone_and_the_bad_ones_fail_with_a_reason(fleet):
    with open_client('local:2') as client:
        records, failures = evaluate_fleet(str(fleet), {}, cluster=client, progress=None)
    assert [os.path.relpath(b, fleet) for b, _ in records] == list(GOOD)
    assert sorted(os.path.relpath(f.name, fleet) for f in failures) == sorted(BAD)
    for failure in failures:
        assert failure.error and '\n' not in failure.error and 'Traceback' not in failure.error
    for bag, record in records:
        alone = evaluate_bag(bag).result
        assert set(record['signals']) == set(alone.signals)
        for name, stats in alone.signals.items():
            assert record['signals'][name] == stats.to_dict(), (bag, name)


def test_the_cli_writes_one_merged_table(fleet, tmp_path, capsys):
    out = {k: tmp_path / f'fleet.{k}' for k in ('json', 'csv', 'md')}
    rc = cli.main(['evaluate', str(fleet), '--recursive', '--cluster', 'local:2',
                   '--json', str(out['json']), '--csv', str(out['csv']),
                   '--markdown', str(out['md'])])
    captured = capsys.readouterr()
    assert rc == 0, captured.err
    failed_lines = [line for line in captured.err.splitlines()
                    if any(os.path.join(str(fleet), bad) in line for bad in BAD)]
    assert len(failed_lines) == 3 and 'Traceback' not in captured.err
    with open(out['csv'], newline='', encoding='utf-8') as stream:
        rows = list(csv.DictReader(stream))
    assert list(rows[0]) == FIELDS
    assert {os.path.relpath(r['bag'], fleet) for r in rows} == set(GOOD)
    signals = {r['name'] for r in rows if r['kind'] == 'error'}
    assert signals == {'joint1', 'joint2', 'path'}
    document = json.loads(out['json'].read_text())
    assert len(document['bags']) == 3 and len(document['failures']) == 3
    assert document['provenance']['numpy_simd']['baseline']
    assert 'robot4/broken.mcap' in out['md'].read_text()


def test_exit_code_is_one_only_when_every_bag_failed(tmp_path, capsys):
    (tmp_path / 'a.mcap').write_bytes(b'junk')
    assert cli.main(['evaluate', str(tmp_path), '--recursive', '--cluster', 'local:1']) == 1
    assert 'could be evaluated' in capsys.readouterr().err
    assert cli.main(['evaluate', str(tmp_path / 'a.mcap'), '--recursive']) == 2  # no folder
    assert cli.main(['evaluate', str(tmp_path), '--recursive', '--output',
                     str(tmp_path / 'o')]) == 2
