"""Test configuration: make the shared helpers in ``robots.py`` importable in any import mode."""

from pathlib import Path
import sys

_HERE = str(Path(__file__).resolve().parent)
if _HERE not in sys.path:
    sys.path.insert(0, _HERE)
