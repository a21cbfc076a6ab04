"""The results-directory tests import their helpers from ``tests/helpers``."""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "helpers"))
