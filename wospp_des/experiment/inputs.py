"""The input files of a sweep: their hashes, recorded in every run's part, and their changes.

A config reads files (a topology's ``path`` and ``positions``) that are part of a
results directory's identity without being part of its ``config_hash``. The manifest
records their sha256 (``inputs``), and so does every ``runs`` part, in its file's
metadata (:data:`~wospp_des.experiment.parts.INPUTS_KEY`: path as written ->
``sha256`` and the resolved ``file``), so that a changed file is found from the parts
alone when the manifest is lost or corrupt: a resumed sweep refuses the directory
(:meth:`wospp_des.experiment.store.ResultStore.open`) and ``wospp check`` reports it
(:func:`wospp_des.experiment.integrity.check_results`), both by :func:`input_changes`.
Parts written before parts recorded their inputs record nothing: they are read as
ever, and only the manifest's ``inputs`` speak for them.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from wospp_des.experiment.parts import INPUTS_KEY

if TYPE_CHECKING:
    from wospp_des.experiment.spec import Experiment

__all__ = [
    "INPUT_KEYS",
    "hash_files",
    "input_changes",
    "input_files",
    "input_records",
    "recorded_inputs",
    "run_inputs",
]


#: Topology keys that name a file (as :func:`wospp_des.topology.build_topology` reads them).
INPUT_KEYS = ("path", "positions")


def input_files(experiment: Experiment) -> dict[str, str]:
    """The files ``experiment`` reads, as written in the config, and their sha256.

    They are part of a results directory's identity without being part of
    ``config_hash``: the manifest records them (``inputs``), each run's ``runs`` part
    records those of its run (:func:`input_records`), and a resumed sweep refuses a
    directory whose inputs changed
    (:meth:`wospp_des.experiment.store.ResultStore.open`). Relative paths are
    resolved against the config's folder, as the topology builder does; a file that
    does not exist is left out (validation has already said so where it matters).
    """
    return {written: record["sha256"] for written, record in input_records(experiment).items()}


def input_records(experiment: Experiment) -> dict[str, dict[str, str]]:
    """The files ``experiment`` reads: path as written -> ``sha256`` and ``file`` (resolved).

    See :func:`input_files`; ``file`` lets ``wospp check`` find the file without the
    config.
    """
    found: dict[str, dict[str, str]] = {}
    base = experiment.base_dir
    for point in experiment.points:
        topology = point.config.get("topology") or {}
        for key in INPUT_KEYS:
            value = topology.get(key)
            if not isinstance(value, str) or value in found:
                continue
            path = Path(value).expanduser()
            if not path.is_absolute() and base is not None:
                path = base / path
            if path.is_file():
                digest = hashlib.sha256(path.read_bytes()).hexdigest()
                found[value] = {"sha256": digest, "file": str(path.resolve())}
    return found


def run_inputs(
    row: dict[str, Any], records: dict[str, dict[str, str]]
) -> dict[str, dict[str, str]]:
    """The input files of the run of ``row`` (its ``topology.path`` and ``.positions``)."""
    found = {}
    for key in INPUT_KEYS:
        value = row.get(f"topology.{key}")
        if isinstance(value, str) and value in records:
            found[value] = records[value]
    return found


def recorded_inputs(metadata: Mapping[bytes, bytes] | None) -> dict[str, dict[str, str]]:
    """The input files a runs part's metadata records (``{}`` if none, or unreadable)."""
    raw = (metadata or {}).get(INPUTS_KEY)
    if raw is None:
        return {}
    try:
        inputs = json.loads(raw)
    except ValueError:
        return {}
    found: dict[str, dict[str, str]] = {}
    if isinstance(inputs, dict):
        for written, record in inputs.items():
            if isinstance(record, dict) and isinstance(record.get("sha256"), str):
                found[str(written)] = {
                    k: v
                    for k, v in record.items()
                    if k in ("sha256", "file") and isinstance(v, str)
                }
    return found


def input_changes(
    recorded: Mapping[str, Mapping[str, int]], current: Mapping[str, str]
) -> list[tuple[str, str]]:
    """The input files the runs parts contradict: (path as written, why).

    Parameters
    ----------
    recorded
        Path as written -> sha256 -> how many runs parts record it
        (:attr:`~wospp_des.experiment.integrity.TableScan.inputs`).
    current
        Path as written -> sha256 of the file now (paths absent are not compared).

    Returns
    -------
    list of (str, str)
        A file whose runs were made from several versions of it, or from another
        version than the one there now, and a sentence saying so.
    """
    found = []
    for written, counts in sorted(recorded.items()):
        if len(counts) > 1:
            versions = ", ".join(f"{h[:12]}... in {n}" for h, n in sorted(counts.items()))
            found.append(
                (
                    written,
                    f"runs made from {len(counts)} versions of input file {written} "
                    f"(sha256 {versions} runs part(s))",
                )
            )
            continue
        ((then, n),) = counts.items()
        now = current.get(written)
        if now is not None and now != then:
            found.append(
                (
                    written,
                    f"input file {written} changed since these results were made "
                    f"(sha256 {then[:12]}... in {n} runs part(s), now {now[:12]}...)",
                )
            )
    return found


def hash_files(files: Mapping[str, str]) -> dict[str, str]:
    """Path as written -> sha256 of the file it names now (files that are gone left out)."""
    hashes = {}
    for written, name in files.items():
        try:
            hashes[written] = hashlib.sha256(Path(name).read_bytes()).hexdigest()
        except OSError:
            continue
    return hashes
