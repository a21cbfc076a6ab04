"""The experiment layer: from a TOML config to result tables.

:mod:`~.validate` reads and checks a config into an :class:`~.spec.Experiment`
(:mod:`~.spec`; the line of a key comes from :mod:`~.toml_lines`), :mod:`~.sweep`
expands its sweep into runs with ids and seeds, :mod:`~.build` turns one run into a
simulation (resolving the primitive and topology names), :mod:`~.runner` runs them
locally or on Dask and :mod:`~.store` writes the Parquet tables, whose column names
are in :mod:`~.columns`.

Importing this package imports none of them, so that light users (the command line's
``--help``) stay fast.
"""
