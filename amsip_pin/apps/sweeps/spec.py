"""Sweep specs: a TOML file of settings, validated whole before any run starts.

```toml
[fixed]                  # settings of every run
scenario = "straight"
duration_s = 6.0

[grid]                   # axes: their product is the grid
controller = ["multi-preview", "predictive"]
seed = [0, 1, 2]

[[cases]]                # optional: combinations that are not a product; each case is
predictor = "paper"      # run over the whole grid (a case may not set a grid axis)
[[cases]]
predictor = "kalman"
order = 2
```

Every key is a field of `ap.SimSettings`. Runs = for each case (or once without cases),
for each combination of the grid: fixed | combination | case. Duplicate settings run once.
"""

from __future__ import annotations

import itertools
import os
import sys
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ...exceptions import SettingError, SweepError
from ...sim.settings import SimSettings

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - Python 3.10
    import tomli as tomllib

#: More runs than this need an explicit yes (`--yes`, `confirm=True`).
MAX_RUNS_UNCONFIRMED = 100_000
_TABLES = ("fixed", "grid", "cases")


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep: its tables and the settings of every run (in spec order)."""

    fixed: dict[str, Any]
    grid: dict[str, list[Any]]
    cases: list[dict[str, Any]]
    runs: tuple[SimSettings, ...]

    @property
    def axes(self) -> tuple[str, ...]:
        """The settings that vary: the grid axes, then those the cases set."""
        extra = [k for c in self.cases for k in c if k not in self.grid]
        return tuple(dict.fromkeys([*self.grid, *extra]))

    def __len__(self) -> int:
        return len(self.runs)


def _check_fields(where: str, table: dict[str, Any]) -> None:
    valid = SimSettings.field_names()
    for key in table:
        if key not in valid:
            raise SweepError(
                f"{where}: unknown setting {key!r}; valid settings: {', '.join(valid)}"
            )


def make_spec(data: dict[str, Any], confirm: bool = False) -> SweepSpec:
    """Validate a spec given as a dict (the parsed TOML); every run's settings are built."""
    if not isinstance(data, dict):
        raise SweepError("a sweep spec is a table with [fixed], [grid] and [[cases]]")
    unknown = set(data) - set(_TABLES)
    if unknown:
        raise SweepError(f"unknown table {sorted(unknown)[0]!r}; a spec has {', '.join(_TABLES)}")
    fixed, grid, cases = data.get("fixed", {}), data.get("grid", {}), data.get("cases", [])
    if not isinstance(fixed, dict) or not isinstance(grid, dict) or not isinstance(cases, list):
        raise SweepError("[fixed] and [grid] are tables, [[cases]] an array of tables")
    _check_fields("[fixed]", fixed)
    _check_fields("[grid]", grid)
    for i, case in enumerate(cases):
        if not isinstance(case, dict):
            raise SweepError(f"[[cases]] #{i + 1} is not a table")
        _check_fields(f"[[cases]] #{i + 1}", case)
        clash = set(case) & set(grid)
        if clash:
            raise SweepError(f"[[cases]] #{i + 1} sets the grid axis {sorted(clash)[0]!r}")
    for axis, values in grid.items():
        if not isinstance(values, list) or not values:
            raise SweepError(f"[grid] {axis} must be a non-empty list of values, got {values!r}")
    if not grid and not cases:
        raise SweepError("the sweep is empty: give a [grid] of lists or [[cases]]")
    count = _count(grid, cases)
    if count > MAX_RUNS_UNCONFIRMED and not confirm:
        raise SweepError(
            f"the sweep has {count:,} runs, more than {MAX_RUNS_UNCONFIRMED:,}: "
            "confirm with --yes (confirm=True)"
        )
    runs, seen = [], set()
    for combo in _combinations(grid, cases):
        merged = {**fixed, **combo}
        try:
            s = SimSettings(**merged)
        except SettingError as exc:
            named = ", ".join(f"{k}={v!r}" for k, v in combo.items())
            raise SweepError(f"the run with {named or 'the fixed settings'}: {exc}") from exc
        key = s.key()
        if key not in seen:
            seen.add(key)
            runs.append(s)
    return SweepSpec(dict(fixed), {k: list(v) for k, v in grid.items()}, list(cases), tuple(runs))


def _count(grid: dict[str, list], cases: list) -> int:
    n = 1
    for values in grid.values():
        n *= len(values)
    return n * max(1, len(cases))


def _combinations(grid: dict[str, list], cases: list[dict]) -> Iterable[dict[str, Any]]:
    axes = list(grid)
    for case in cases or [{}]:
        for values in itertools.product(*(grid[a] for a in axes)):
            yield {**dict(zip(axes, values, strict=True)), **case}


def load_spec(path: str | Path, confirm: bool = False) -> SweepSpec:
    """Read and validate a TOML sweep spec."""
    if not isinstance(path, str | os.PathLike):
        raise SweepError(
            f"a sweep spec is a SweepSpec, a dict or the path of a TOML file, got {path!r}"
        )
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise SweepError(f"sweep spec not found: {path}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise SweepError(f"cannot read the sweep spec {path}: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise SweepError(f"{path} is not valid TOML: {exc}") from exc
    try:
        return make_spec(data, confirm)
    except SweepError as exc:
        raise SweepError(f"{path}: {exc}") from exc
