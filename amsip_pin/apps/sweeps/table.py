"""The results table of a sweep: ``DIR/results.parquet``, one row per run.

Columns: every `SimSettings` field under its own name (scalars as they are; tables and lists
as JSON text), `key` (`SimSettings.key()`), `status` (ok | error | diverged), `error`, the
metrics of `METRICS`, `wall_s` and `version` (of amsip_pin). The file is rewritten whole
through a temporary file and a rename, so it is always a complete table.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import fields
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ...exceptions import SweepError
from ...sim.settings import SimSettings

#: The metric columns (`sim.metrics.run_metrics`, NaN where they do not apply; `used_K_v`
#: is the gain the run resolved, its `K_v` metric).
METRICS = (
    "mean_amsip",
    "min_clearance_m",
    "rms_hand_error_m",
    "max_hand_error_m",
    "rms_prediction_error_rad",
    "rms_no_motion_error_rad",
    "noise_gain_measured",
    "used_K_v",
)
STATUSES = ("ok", "error", "diverged")
_SCALARS = {
    "str": pa.string(),
    "int": pa.int64(),
    "float": pa.float64(),
    "bool": pa.bool_(),
    "float | None": pa.float64(),
    "str | None": pa.string(),
}


def _setting_type(annotation: object) -> pa.DataType | None:
    """The column type of a settings field (None: stored as JSON text)."""
    return _SCALARS.get(str(annotation))


def setting_columns() -> dict[str, pa.DataType]:
    """Settings column name -> type (JSON-text columns are strings)."""
    return {f.name: _setting_type(f.type) or pa.string() for f in fields(SimSettings)}


def schema() -> pa.Schema:
    cols = [(n, t) for n, t in setting_columns().items()]
    cols += [("key", pa.string()), ("status", pa.string()), ("error", pa.string())]
    cols += [(m, pa.float64()) for m in METRICS]
    cols += [("wall_s", pa.float64()), ("version", pa.string())]
    names = [n for n, _ in cols]
    # a metric named like a setting (K_v) is the value the run used: prefix it
    cols = [
        ((f"used_{n}" if names.count(n) > 1 and i >= len(setting_columns()) else n), t)
        for i, (n, t) in enumerate(cols)
    ]
    return pa.schema(cols)


def metric_column(name: str) -> str:
    """The column of a metric (`used_K_v` for the gain the run used)."""
    return f"used_{name}" if name in setting_columns() else name


def settings_row(s: SimSettings) -> dict[str, Any]:
    """The settings columns of one run."""
    d = s.to_dict()
    out = {}
    for f in fields(SimSettings):
        v = d[f.name]
        out[f.name] = v if _setting_type(f.type) is not None else json.dumps(v, sort_keys=True)
    return out


class ResultsTable:
    """The rows of ``results.parquet`` in memory, new ones added and flushed atomically."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.rows: list[dict[str, Any]] = []
        self._pending = 0
        if self.path.exists():
            self.rows = read_rows(self.path)
        self.keys = {r["key"] for r in self.rows}

    def add(self, row: dict[str, Any]) -> None:
        if row["key"] in self.keys:  # every run exactly once
            return
        self.rows.append(row)
        self.keys.add(row["key"])
        self._pending += 1

    @property
    def pending(self) -> int:
        return self._pending

    def flush(self) -> None:
        """Write every row: a temporary file in the folder, then a rename."""
        if not self._pending and self.path.exists():
            return
        table = pa.Table.from_pylist(self.rows, schema=schema())
        fd, tmp = tempfile.mkstemp(prefix=".results.", suffix=".parquet", dir=self.path.parent)
        os.close(fd)
        try:
            pq.write_table(table, tmp)
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self._pending = 0


def read_rows(path: str | Path) -> list[dict[str, Any]]:
    """The rows of a results table (SweepError naming a damaged or foreign file)."""
    path = Path(path)
    try:
        table = pq.read_table(path)
        missing = set(schema().names) - set(table.column_names)
        rows = None if missing else table.select(schema().names).to_pylist()
    except (OSError, ValueError, pa.ArrowException) as exc:  # ValueError: text not UTF-8
        raise SweepError(
            f"the results table {path} cannot be read ({exc}); move it away to start afresh"
        ) from exc
    if rows is None:
        raise SweepError(
            f"the results table {path} lacks the columns {sorted(missing)} "
            "(made by another version?); move it away to start afresh"
        )
    return rows
