"""Regenerate the golden set: run the cut of each shipped config and store its tables.

Usage (from the repository root, the package importable)::

    python tests/golden/regenerate.py              # every shipped config
    python tests/golden/regenerate.py quickstart   # only these configs

For each config it runs the golden cut (``tests/helpers/golden.py``: two seeds, a short
horizon, sweep axes cut to their first and last value) on the SimPy engine, and on the
vector engine where that engine runs the config; the two must give the same tables
(the regeneration stops otherwise), which are written to
``tests/golden/<config>/{runs.csv, metrics.csv, golden.json}``. Folders of configs that
are no longer shipped are removed. Regenerate only for a deliberate change of results,
and name the configs whose tables moved in ``CHANGES.md``.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/: the helpers package

from helpers import golden


def main(argv: list[str]) -> int:
    """Regenerate the golden files of the configs named in ``argv`` (all when empty)."""
    names = argv or golden.shipped()
    unknown = [n for n in names if n not in golden.shipped()]
    if unknown:
        print(f"not a shipped config: {', '.join(unknown)}", file=sys.stderr)
        return 2
    if not argv:
        for folder in golden.GOLDEN.iterdir():
            if folder.is_dir() and folder.name not in names and (folder / "golden.json").exists():
                shutil.rmtree(folder)
                print(f"removed {folder.name} (no longer shipped)")
    for name in names:
        engines = [e for e in golden.ENGINES if golden.supports(name, e)]
        tables = golden.run_cut(name, engines[0])
        for engine in engines[1:]:
            diff = golden.differences(tables, golden.run_cut(name, engine))
            if diff:
                print(f"{name}: the {engine} engine differs from {engines[0]}:", file=sys.stderr)
                print("\n".join(diff), file=sys.stderr)
                return 1
        folder = golden.store(name, tables, engines)
        rows = {t: len(v["rows"]) for t, v in tables.items()}
        print(
            f"{folder.name}: {rows['runs']} runs, {rows['metrics']} metric rows ({', '.join(engines)})"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
