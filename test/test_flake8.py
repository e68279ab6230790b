"""flake8 (ament_flake8's configuration, max line 99), as ament_python packages run it."""

import os

from ament_flake8.main import main_with_errors
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.flake8
@pytest.mark.linter
def test_flake8():
    paths = [os.path.join(ROOT, p) for p in
             ('flexarm_control', 'flexarm_plants', 'test', 'benchmarks', 'launch', 'setup.py')]
    rc, errors = main_with_errors(argv=[p for p in paths if os.path.exists(p)])
    assert rc == 0, 'Found %d code style errors / warnings:\n' % len(errors) + '\n'.join(errors)
