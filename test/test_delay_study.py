"""The computation-delay study: its verdicts, its runs, and the delay-robust gains."""

import math

from numpy.testing import assert_allclose
import pytest

from flexarm_control.experiments import cmm, delay_study, flywheel, runner


@pytest.mark.parametrize('values, expected', [
    ([1.0, 1.1], 'unchanged'), ([1.0, 1.3], 'worse'), ([1.0, 2.5], 'much worse'),
    ([1.0, 150.0], 'unstable'), ([1.0, math.nan], 'unstable'), ([1.0, 0.5], 'better'),
    ([0.0, 0.0], 'unchanged')])
def test_verdicts(values, expected):
    assert delay_study.verdict(values) == expected


def test_the_study_covers_every_tuned_law_of_the_three_studies():
    exps = delay_study.experiments()
    laws = {delay_study.law_of(e) for e in exps.values()}
    assert {law for study, law in laws if study == 'flywheel'} == {
        'pid', 'tarokh', 'dic', 'ddic'}
    assert {law for study, law in laws if study == 'flexible-arm'} == {
        'gpi', 'pi', 'integral'}
    assert {law for study, law in laws if study == 'cmm'} == {
        'pi (rigid)', 'ptc (rigid)', 'pi (flexible)', 'ptc (flexible)'}
    assert len(exps) == 42


def test_rows_are_the_study_metrics_of_the_delayed_plain_loop():
    name = 'cmm-flexible-ptc-93.8'
    (row,) = delay_study.run_delay_study((0, 1), [name], cluster='local:1')
    e = cmm.get_experiment(name)
    direct = [cmm.evaluate(e, runner.run_plain_loop(e, command_delay_samples=d))
              ['contour']['max'] for d in (0, 1)]
    assert_allclose(row['values'], direct, rtol=1e-12)
    assert row['metric'] == 'contour max [mm]'
    assert row['values'][1] > 1.9 * row['values'][0] and row['verdict'] == 'worse'


def test_the_redesigned_flexible_ptc_undoes_most_of_the_delay():
    name = 'cmm-flexible-ptc-37.5'
    e = cmm.get_experiment(name)

    def contour(experiment, delay):
        recording = runner.run_plain_loop(experiment, command_delay_samples=delay)
        return cmm.evaluate(experiment, recording)['contour']['max']

    ideal, delayed = contour(e, 0), contour(e, 1)
    robust = contour(delay_study.with_configs(
        e, {'cmm_flexible_ptc.yaml': 'cmm_flexible_ptc_delay1.yaml'}), 1)
    assert delayed > 1.8 * ideal
    assert robust < 1.1 * ideal


def test_the_retuned_tarokh_law_chatters_less_with_the_delay():
    e = flywheel.get_experiment('flywheel-tarokh-circle-coupled')

    def chattering(experiment):
        m = flywheel.evaluate(experiment,
                              runner.run_plain_loop(experiment, command_delay_samples=1))
        return sum(m.chattering.values()) / 2.0

    committed = chattering(e)
    robust = chattering(delay_study.with_configs(
        e, {'flywheel_tarokh.yaml': 'flywheel_tarokh_delay1.yaml'}))
    assert robust < 0.5 * committed


@pytest.mark.parametrize('argv, message', [
    (['--configs', 'no-equals-sign'], 'COMMITTED=REPLACEMENT'),
    (['--delays', '-1'], '--delays must be >= 0'),
    (['--names', 'flywheel-nothing'], 'unknown experiments: flywheel-nothing')])
def test_command_line_errors_are_one_line(argv, message, capsys):
    assert delay_study.main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and err.count('\n') == 1


def test_the_json_holds_the_rows_and_where_they_came_from(tmp_path, capsys):
    import json
    name = 'cmm-flexible-ptc-93.8'
    out = tmp_path / 'delay.json'
    assert delay_study.main(['--delays', '0', '1', '--names', name, '--json', str(out),
                             '--cluster', 'local:1']) == 0
    assert name in capsys.readouterr().out  # the table
    saved = json.loads(out.read_text())
    assert saved['delays'] == [0, 1]
    (row,) = saved['rows']
    assert row['values'][1] > 1.9 * row['values'][0]
    assert saved['provenance']['numpy_simd'] and 'package_version' in saved['provenance']['code']


def test_a_negative_delay_is_a_usage_error(capsys):
    assert delay_study.main(['--delays', '-1']) == 2
    assert '--delays must be >= 0' in capsys.readouterr().err
