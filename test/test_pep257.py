"""pep257 docstring check (ament_pep257), as ament_python packages run it."""

import os

from ament_pep257.main import main
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.linter
@pytest.mark.pep257
def test_pep257():
    paths = [os.path.join(ROOT, p) for p in ('flexarm_control', 'flexarm_plants', 'test')]
    rc = main(argv=paths)
    assert rc == 0, 'Found code style errors / warnings'
