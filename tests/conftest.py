"""Shared test set-up: the tests folder is importable (test helpers live beside tests)."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
