"""The experiment layer: from a TOML config to result tables.

:mod:`~.validate` reads and checks a config into an :class:`~.spec.Experiment`
(:mod:`~.spec`; the line of a key comes from :mod:`~.toml_lines`), :mod:`~.sweep`
expands its sweep into runs with ids and seeds, :mod:`~.build` turns one run into a
simulation (resolving the primitive and topology names), :mod:`~.one_run` does one
run, :mod:`~.runner` runs a sweep's runs on an executor (:mod:`~.executors`: in this
process, a process pool or Dask) and :mod:`~.store` writes the results directory: its
Parquet part files (:mod:`~.parts`, column names in :mod:`~.columns`), checked and
repaired by :mod:`~.integrity`, one writer at a time (:mod:`~.lock`).

Importing this package imports none of them, so that light users (the command line's
``--help``) stay fast.
"""
