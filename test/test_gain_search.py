"""The Optuna gain search: trials as cluster tasks, refused gains, a reproducible front."""

import hashlib
import os

import pytest

from flexarm_control.cluster import open_client
from flexarm_control.experiments import gain_search, runner

SECONDS = 0.6  # a fraction of the circle: the machinery, not the tuning, is tested


@pytest.fixture(scope='module')
def client():
    with open_client('local:2') as c:
        yield c


def _config_digest():
    folder = runner.config_dir()
    return {name: hashlib.sha256(open(os.path.join(folder, name), 'rb').read()).hexdigest()
            for name in sorted(os.listdir(folder)) if name.endswith('.yaml')}


def test_same_seed_and_workers_give_the_same_front_and_nothing_outside_output(
        client, tmp_path):
    before = _config_digest()
    runs = []
    for _ in range(2):
        trials, committed = gain_search.search('pid', 6, seed=3, cluster=client,
                                               stop_after=SECONDS)
        runs.append([(t.number, t.factors, t.values, t.on_front) for t in trials])
    assert runs[0] == runs[1]
    assert committed.values and all(f == 1.0 for f in committed.factors.values())
    assert any(on_front for *_, on_front in runs[0])
    csv_path, png_path = gain_search.write_front('pid', trials, committed,
                                                 ('rms', 'chattering'), str(tmp_path))
    assert os.path.dirname(csv_path) == str(tmp_path) and os.path.getsize(png_path) > 0
    lines = open(csv_path).read().splitlines()
    assert lines[0].startswith('trial,kind,on_front') and len(lines) == 1 + 1 + 6
    assert _config_digest() == before  # a search never writes config/


def test_the_front_is_not_dominated():
    pts = [gain_search.Trial(i, {}, {'rms': a, 'chattering': b})
           for i, (a, b) in enumerate([(1, 5), (2, 2), (3, 3), (5, 1), (0.5, 9)])]
    front = [t.number for t in pts if gain_search._on_front(t, pts, ('rms', 'chattering'))]
    assert front == [0, 1, 3, 4]  # (3, 3) is dominated by (2, 2)


def test_gains_a_law_refuses_are_never_run(client, monkeypatch):
    bad = gain_search.trial_experiment('dic', {'k': -1.0}, 'dic-negative', SECONDS)
    assert 'k' in gain_search.refusal(bad)
    ran = []
    real = gain_search._evaluate

    def spy(pairs, client_, objectives):
        ran.extend(e.name for _, e in pairs)
        return real(pairs, client_, objectives)
    # Refuse every second trial as a stability condition would.
    monkeypatch.setattr(gain_search, 'refusal',
                        lambda e: 'refused for the test' if e.name.endswith(('1', '3'))
                        else None)
    monkeypatch.setattr(gain_search, '_evaluate', spy)
    trials, _ = gain_search.search('dic', 4, seed=0, cluster=client, stop_after=SECONDS)
    refused = [t for t in trials if t.refused]
    assert [t.number for t in refused] == [1, 3]
    assert all(t.values is None and not t.on_front for t in refused)
    assert not any(name.endswith(('trial1', 'trial3')) for name in ran)
