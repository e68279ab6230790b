"""The S2 sensitivity sweep: its grid, the claims' margins, and a small sweep end to end."""

import json
import os

import pytest

from flexarm_control.cluster import open_client
from flexarm_control.experiments import sensitivity


def test_the_sweep_crosses_every_effect_with_every_delay_in_500_runs_or_more():
    runs = sensitivity.experiments()
    assert len(runs) >= 500 and len({e.name for e in runs}) == len(runs)
    chosen = sensitivity.settings()
    for effect, levels in sensitivity.LEVELS.items():
        if effect == 'delay' or (effect == 'torque_noise'
                                 and not sensitivity.rig_has_torque_noise()):
            continue
        for level in levels:
            delays = {s['delay'] for s in chosen if s[effect] == level}
            assert delays == set(sensitivity.LEVELS['delay']), (effect, level)
    run = next(e for e in runs if e.info['setting'] == 'd3-enc10')
    assert sensitivity.plain_options(run) == {'command_delay_samples': 3}
    assert dict(run.plant_overrides)['rig.encoder_step'] == pytest.approx(3.14159e-4, rel=1e-5)


def _row(law, setting, reference, max_, rms, chattering):
    return {'law': law, 'setting': setting, 'reference': reference, 'max': max_, 'rms': rms,
            'chattering': chattering}


def test_claims_hold_with_their_margins():
    rows = [_row('pid', 's', 'circle', 2.0, 1.0, 9.0),
            _row('tarokh', 's', 'circle', 3.0, 2.0, 3.0),
            _row('dic', 's', 'circle', 1.0, 1.25, 1.0),
            _row('ddic', 's', 'circle', 4.0, 3.0, 2.0)]
    (entry,) = sensitivity.claims(rows)
    assert entry['dic_lowest_max'] == pytest.approx(2.0) and entry['dic_lowest_max_holds']
    assert entry['dic_lowest_rms'] == pytest.approx(0.8) and not entry['dic_lowest_rms_holds']
    assert entry['pid_highest_chattering'] == pytest.approx(3.0)
    rows[0]['rms'] = float('nan')  # a diverged run: no verdict, not a false one
    (entry,) = sensitivity.claims(rows)
    assert entry['dic_lowest_rms'] is None and not entry['dic_lowest_rms_holds']


def test_a_small_sweep_runs_on_the_cluster_writes_its_map_and_resumes(tmp_path):
    chosen = [s for s in sensitivity.settings() if s['name'] in ('d0', 'd2')]
    with open_client('local:2') as client:
        first = sensitivity.run_sweep(str(tmp_path), cluster=client, progress=None,
                                      chosen=chosen, stop_after=0.3)
        again = sensitivity.run_sweep(str(tmp_path), cluster=client, progress=None,
                                      chosen=chosen, stop_after=0.3, resume=True)
    assert not first['failures'] and len(first['rows']) == 2 * 4 * 3
    assert len(again['resumed']) == 24 and again['summary'] == first['summary']
    for name in ('sweep.md', 'sweep.json', 'runs.csv', 'sensitivity_map.png'):
        assert os.path.getsize(tmp_path / name) > 0, name
    document = json.loads((tmp_path / 'sweep.json').read_text())
    assert [s['name'] for s in document['summary']] == ['d0', 'd2']
