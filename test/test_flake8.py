"""Code style: PEP 8 and pep257 docstrings (ROS 2's ament_flake8 / ament_pep257 conventions).

ament_flake8 is not on PyPI; this runs flake8 with flake8-docstrings and flake8-import-order
under the repository's setup.cfg (max line 99, Google import order, ament_pep257's ignores).
"""

from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parents[1]


def test_flake8_and_pep257():
    result = subprocess.run([sys.executable, '-m', 'flake8', 'tpp_ros', 'test', 'benchmarks',
                             'setup.py'], cwd=ROOT, capture_output=True, text=True)
    assert result.returncode == 0, f'flake8 found problems:\n{result.stdout}{result.stderr}'
