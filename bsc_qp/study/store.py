"""Crash-safe storage of study runs: ``runs.csv`` plus one path file per run.

Layout of a study folder ``DIR``::

    DIR/runs.csv            one row per finished run; the source of truth for numbers
    DIR/runs/<stem>.npz     the run's true (x, y) path [m, map frame] and t [s], compressed,
                            plus the scenario geometry (JSON) for trajectory plots
    DIR/operators.json      the simulated operators' parameters per study
    DIR/summary.json, DIR/report.md, DIR/*.png   rebuilt by :func:`bsc_qp.study.rebuild.write_report`

Durability. Only the main process writes. A finished run's path file is written
to a temporary name and moved into place with :func:`os.replace` (atomic), then
its CSV row is appended and the file is flushed and ``fsync``-ed. A row counts
only when its line ends with a newline and has the header's number of fields;
a truncated last line (a crash mid-write) is ignored when reading and cut off
before the next append, so the CSV is never corrupt.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..sim.metrics import METRIC_NAMES
from .design import BSC_CONTROLLERS, STUDIES, VALIDATION_CONDITIONS

__all__ = [
    "ADDED_COLUMNS",
    "COLUMNS",
    "CsvHeaderError",
    "METRIC_KEYS",
    "SOURCES",
    "append_row",
    "load_path",
    "operator_id",
    "operator_sort_key",
    "order_rank",
    "plan_order_key",
    "read_rows",
    "row_key",
    "save_path",
    "write_json_atomic",
]

#: Metric keys of the simulator's ``EpisodeRecord.metrics`` (one list, owned by the simulator).
METRIC_KEYS: tuple[str, ...] = tuple(METRIC_NAMES)

#: Columns of ``runs.csv`` in order.
COLUMNS: tuple[str, ...] = (
    "study",
    "source",
    "operator",
    "scenario",
    "condition",
    "controller",
    "seed",
    "replicate",
    "order",
    "delay_s",
    "delay_min_s",
    "delay_max_s",
    "visual_delay_s",
    "visual_delay_min_s",
    "visual_delay_max_s",
    "drift_rad_per_s",
    "drift_model",
    *METRIC_KEYS,
    "restarts",
    "input_lag_median_s",
    "input_lag_p95_s",
    "wall_s",
    "error",
    "path_file",
)

#: Columns added after the first release, with the value rows of older files get. A ``runs.csv``
#: whose header is :data:`COLUMNS` without some of these is read (and upgraded on the next append).
#: Files from before ``drift_model`` existed were made with the frame-rotation model (the only one).
#: ``commanded_stall_s`` (added December 2026) is unknown (NaN) in older files. Files from before
#: people could drive (``source``, ``restarts``, ``input_lag_*_s``; :mod:`bsc_qp.drive`) hold simulated runs.
#: The who-closes-in metrics (``person_approaching_collisions``, ``*_approaching_*``; issue 20) are unknown
#: (NaN) in older files.
ADDED_COLUMNS: dict[str, Any] = {
    "replicate": 0,
    "drift_model": "frame-rotation",
    "commanded_stall_s": math.nan,
    "source": "sim",
    "restarts": 0,
    "input_lag_median_s": math.nan,
    "input_lag_p95_s": math.nan,
    "person_approaching_collisions": math.nan,
    "robot_approaching_min_clearance_m": math.nan,
    "person_approaching_min_clearance_m": math.nan,
    "robot_approaching_close_s": math.nan,
    "person_approaching_close_s": math.nan,
}

#: Values of the ``source`` column: who drove the run. ``sim``: a simulated operator
#: (:mod:`bsc_qp.sim.operators`), ``operator`` is its 0-based index; ``human``: a person in the
#: browser kit (:mod:`bsc_qp.drive`), ``operator`` is the participant's pseudonym (text starting with
#: a letter, so it never reads as a simulated operator's index). ``restarts`` counts the attempts of a
#: human run that were interrupted (server killed, tab closed) before the recorded one;
#: ``input_lag_median_s`` / ``input_lag_p95_s`` are the delay from the page's stamp of an input event
#: to the control tick whose controller first used it, beyond the injected input latency [s].
SOURCES: tuple[str, ...] = ("sim", "human")

_INT_COLUMNS = {"seed", "replicate", "order", "collisions", "robot_at_fault_collisions",
                "person_approaching_collisions", "fallback_count", "restarts"}
_STR_COLUMNS = {"study", "source", "scenario", "condition", "controller", "drift_model", "error", "path_file"}


def operator_id(value: Any) -> int | str:
    """An ``operator`` value as stored: a simulated operator's index (int) or a participant's pseudonym (str).

    Text that is a canonical integer (``"7"``, not ``"07"``) is an index; anything else stays text.
    """
    if isinstance(value, bool):
        raise ValueError(f"operator must be an index or a pseudonym, got {value!r}")
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating) and float(value).is_integer():
        return int(value)
    text = str(value).strip()
    try:
        number = int(text)
    except ValueError:
        return text
    return number if str(number) == text else text


def operator_sort_key(value: Any) -> tuple[int, int, str]:
    """Sort key of ``operator`` values: simulated operators' indices first (numerically), then pseudonyms."""
    op = operator_id(value)
    return (0, op, "") if isinstance(op, int) else (1, 0, op)


def _format(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool | np.bool_):
        return "True" if value else "False"
    if isinstance(value, float | np.floating):
        return repr(float(value))  # round-trips exactly
    if isinstance(value, int | np.integer):
        return str(int(value))
    return " ".join(str(value).split())  # one line, no control characters


def _parse(column: str, text: str) -> Any:
    if column in _STR_COLUMNS:
        return text
    if column == "operator":
        if text == "":
            raise ValueError("empty operator")
        return operator_id(text)
    if column == "success":
        return text == "True"
    if text == "" and column in ADDED_COLUMNS:
        return ADDED_COLUMNS[column]
    if text == "":
        return math.nan
    if column in _INT_COLUMNS:
        try:
            return int(text)
        except ValueError:
            return float(text)  # nan for a failed run
    return float(text)


def row_key(row: Mapping[str, Any]) -> tuple[str, int | str, str, str, int]:
    """Resume key of a CSV row: (study, operator, condition, controller, seed)."""
    return (str(row["study"]), operator_id(row["operator"]), str(row["condition"]), str(row["controller"]),
            int(row["seed"]))


#: The order of studies, conditions and controllers in tables, reports and sorted rows (one copy).
STUDY_ORDER = STUDIES
#: Condition order of the plans (the dynamic study's "manual", "bsc" are among the validation study's).
CONDITION_ORDER = tuple(c.name for c in VALIDATION_CONDITIONS)
CONTROLLER_ORDER = ("manual", *BSC_CONTROLLERS)


def order_rank(value: str, order: Sequence[str]) -> tuple[int, str]:
    """Sort key of a name in one of the order tables: the known names in the table's order, then the unknown ones
    alphabetically."""
    try:
        return (list(order).index(value), "")
    except ValueError:
        return (len(order), value)


def plan_order_key(row: Mapping[str, Any]) -> tuple:
    """Sort key putting rows in the studies' plan order: study, source, replicate, operator, condition, controller,
    seed.

    Independent of the order in which parallel workers finished (the CSV's order).
    """
    return (
        order_rank(str(row["study"]), STUDY_ORDER),
        order_rank(str(row.get("source", "sim")), SOURCES),
        int(row.get("replicate", 0)),
        operator_sort_key(row["operator"]),
        order_rank(str(row["condition"]), CONDITION_ORDER),
        order_rank(str(row["controller"]), CONTROLLER_ORDER),
        int(row["seed"]),
    )


class CsvHeaderError(ValueError):
    """``runs.csv`` has a header other than :data:`COLUMNS` (another tool's file or another version)."""


def _header_error(path: Path, header: list[str]) -> CsvHeaderError:
    missing = [c for c in COLUMNS if c not in header]
    unknown = [c for c in header if c not in COLUMNS]
    parts = []
    if missing:
        parts.append(f"missing columns {', '.join(missing)}")
    if unknown:
        parts.append(f"unknown columns {', '.join(unknown)}")
    if not parts:
        parts.append("columns in another order or repeated")
    return CsvHeaderError(f"{path}: unexpected runs.csv header: {'; '.join(parts)}")


def _accepted_header(header: list[str]) -> bool:
    """True for :data:`COLUMNS` or an older header: :data:`COLUMNS` without some :data:`ADDED_COLUMNS`."""
    return tuple(header) == tuple(c for c in COLUMNS if c in header) and set(COLUMNS) - set(header) <= set(
        ADDED_COLUMNS
    )


def _complete_prefix_length(data: bytes) -> int:
    """Byte length of ``data`` up to and including its last newline."""
    return data.rfind(b"\n") + 1


def read_rows(csv_path: str | os.PathLike[str]) -> list[dict[str, Any]]:
    """Read ``runs.csv``; typed values, incomplete or malformed lines ignored.

    When a key occurs more than once (a retried run) the last row wins. Rows come in plan
    order (:func:`plan_order_key`), not in the file's completion order, so everything built
    from them is the same for any number of worker processes.

    Returns:
        Rows as dicts keyed by :data:`COLUMNS` (columns an older file lacks get their
        :data:`ADDED_COLUMNS` value); an empty list if the file does not exist.

    Raises:
        CsvHeaderError: The header is neither :data:`COLUMNS` nor an older one; the message names
            the file and the missing / unknown columns.
    """
    path = Path(csv_path)
    if not path.exists():
        return []
    data = path.read_bytes()
    text = data[: _complete_prefix_length(data)].decode("utf-8", errors="replace")
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    if header is None:
        return []
    if not _accepted_header(header):
        raise _header_error(path, header)
    defaults = {c: v for c, v in ADDED_COLUMNS.items() if c not in header}
    by_key: dict[tuple, dict[str, Any]] = {}
    for fields in reader:
        if len(fields) != len(header):
            continue
        try:
            parsed = {c: _parse(c, f) for c, f in zip(header, fields, strict=True)}
            row = {c: parsed[c] if c in parsed else defaults[c] for c in COLUMNS}
            key = row_key(row)
        except (ValueError, TypeError):
            continue
        by_key[key] = row
    return sorted(by_key.values(), key=plan_order_key)


def _upgrade_header(path: Path) -> None:
    """Rewrite an older ``runs.csv`` (header without some :data:`ADDED_COLUMNS`) with :data:`COLUMNS`, atomically.

    Complete rows keep their text; the added columns get their default. No-op for a current file.
    """
    with open(path, encoding="utf-8", newline="") as fh:
        first = fh.readline()
    header = next(csv.reader([first]), None) if first.endswith("\n") else None
    if header is None or tuple(header) == COLUMNS or not _accepted_header(header):
        return
    data = path.read_bytes()
    reader = csv.reader(io.StringIO(data[: _complete_prefix_length(data)].decode("utf-8", errors="replace")))
    next(reader)
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(COLUMNS)
    for fields in reader:
        if len(fields) != len(header):
            continue  # malformed: read_rows would skip it too
        old = dict(zip(header, fields, strict=True))
        writer.writerow([old[c] if c in old else _format(ADDED_COLUMNS[c]) for c in COLUMNS])
    write_bytes_atomic(path, buf.getvalue().encode())


def append_row(csv_path: str | os.PathLike[str], row: Mapping[str, Any]) -> None:
    """Append one row to ``runs.csv`` durably (flush + fsync); create it with a header.

    A truncated last line left by an earlier crash is cut off first; a file with an older
    header is first rewritten with the current one (:func:`_upgrade_header`).
    """
    path = Path(csv_path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.exists() and path.stat().st_size:
        _upgrade_header(path)
    if path.exists():
        size = path.stat().st_size
        with open(path, "rb") as fh:
            if size:
                fh.seek(size - 1)
            complete = fh.read(1) == b"\n"
            if complete:
                keep = size
            else:  # rare: a crash left a partial line; find the last newline
                fh.seek(0)
                keep = _complete_prefix_length(fh.read())
        if keep != size:
            with open(path, "r+b") as fh:
                fh.truncate(keep)
                fh.flush()
                os.fsync(fh.fileno())
        new = keep == 0
    else:
        new = True
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    if new:
        writer.writerow(COLUMNS)
    writer.writerow([_format(row.get(c)) for c in COLUMNS])
    with open(path, "a", encoding="utf-8", newline="") as fh:
        fh.write(buf.getvalue())
        fh.flush()
        os.fsync(fh.fileno())


def environment() -> dict[str, Any]:
    """What decides the last bits of a run's floats: the numpy version and the CPU features its dispatch uses.

    A study or sweep folder records it in its metadata file (``sweep.json`` / the study's ``operators.json``
    entry, key ``environment``), so a rerun can demand bit-identical rows where the environment matches and a
    stated tolerance where it does not (numpy's SIMD kernels differ between CPUs in the last bit).
    """
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as feats
    except ImportError:  # numpy < 2
        from numpy.core._multiarray_umath import __cpu_features__ as feats  # type: ignore[no-redef]
    return {"numpy": np.__version__, "cpu_features": sorted(k for k, v in feats.items() if v)}


def write_bytes_atomic(path: str | os.PathLike[str], data: bytes) -> None:
    """Write ``data`` to ``path`` atomically, creating its folder (the simulator's one atomic writer)."""
    from ..sim.files import write_bytes_atomic as write

    write(path, data, make_parents=True)


def write_json_atomic(path: str | os.PathLike[str], obj: Any) -> None:
    """Write ``obj`` as indented, key-sorted JSON atomically."""
    write_bytes_atomic(path, (json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n").encode())


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.floating):
        return float(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, tuple | set):
        return list(obj)
    return str(obj)


def save_path(
    path: str | os.PathLike[str], t_s: Iterable[float], x_m: Iterable[float], y_m: Iterable[float], geometry: Any
) -> None:
    """Save a run's true path (map frame) and scenario geometry as a compressed ``.npz``, atomically."""
    buf = io.BytesIO()
    np.savez_compressed(
        buf,
        t=np.asarray(list(t_s) if not isinstance(t_s, np.ndarray) else t_s, dtype=np.float32),
        x=np.asarray(list(x_m) if not isinstance(x_m, np.ndarray) else x_m, dtype=np.float32),
        y=np.asarray(list(y_m) if not isinstance(y_m, np.ndarray) else y_m, dtype=np.float32),
        geometry=np.array(json.dumps(geometry, default=_json_default)),
    )
    write_bytes_atomic(path, buf.getvalue())


def load_path(path: str | os.PathLike[str]) -> dict[str, Any] | None:
    """Load a path file saved by :func:`save_path`; None if missing or unreadable.

    Returns:
        ``{"t": array, "x": array, "y": array, "geometry": object}``.
    """
    try:
        with np.load(path, allow_pickle=False) as data:
            return {
                "t": np.asarray(data["t"], dtype=float),
                "x": np.asarray(data["x"], dtype=float),
                "y": np.asarray(data["y"], dtype=float),
                "geometry": json.loads(str(data["geometry"])),
            }
    except (OSError, KeyError, ValueError):
        return None
