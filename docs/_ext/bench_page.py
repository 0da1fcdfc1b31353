"""The benchmark page from an `amsip-pin bench --json` file: reStructuredText lines.

Generic over the benchmarks: each one is a section with its docstring (from
`benchmarks.suite.BENCHMARKS`, the clone's harness), a table of its scalar results (nested dicts
flattened as ``a.b``) and one table per list of rows. The targets (``meets_*`` keys) are
gathered in one table first. Nothing is typed by hand: a new benchmark, or a new run written
over the file, changes the page.
"""

from __future__ import annotations

import inspect
import re
from typing import Any

META_LABELS = {
    "time": "measured at",
    "command": "command",
    "commit": "commit",
    "quick": "quick mode (fewer repeats)",
    "machine": "architecture",
    "cpu_model": "CPU",
    "cpus": "cores",
    "memory_GB": "memory [GB]",
    "os": "system",
    "python": "Python",
    "wall_s": "wall time of the whole run [s]",
    "note": "note",
}


def fmt(value: Any) -> str:
    """A result as table text: floats to 4 significant digits, large ones grouped."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return f"{value:,}"
    if isinstance(value, float):
        if value != value:  # NaN
            return "nan"
        if abs(value) >= 1e4:
            return f"{value:,.0f}"
        if value == 0 or abs(value) >= 1e-3:
            return f"{value:.4g}"
        return f"{value:.3e}"
    if isinstance(value, list) and all(not isinstance(v, dict | list) for v in value):
        return ", ".join(fmt(v) for v in value)
    return str(value)


def cell(text: str) -> str:
    """Table text made safe for reStructuredText."""
    text = re.sub(r"([*`|_\\])", r"\\\1", text)
    return text if text.strip() else "\u2013"


def table(header: list[str], rows: list[list[str]]) -> list[str]:
    lines = [".. list-table::", "   :header-rows: 1", "   :class: amsip-table", ""]
    for row in [header, *rows]:
        lines.append("   * - " + cell(row[0]))
        lines += ["     - " + cell(c) for c in row[1:]]
    return [*lines, ""]


def flatten(data: dict, prefix: str = "") -> tuple[list[tuple[str, Any]], list[tuple[str, list]]]:
    """Scalars (dotted keys) and lists of row dicts of one benchmark's result."""
    scalars: list[tuple[str, Any]] = []
    tables: list[tuple[str, list]] = []
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            s, t = flatten(value, name + ".")
            scalars += s
            tables += t
        elif isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
            tables.append((name, value))
        else:
            scalars.append((name, value))
    return scalars, tables


def row_table(rows: list[dict]) -> list[str]:
    header: list[str] = []
    for r in rows:
        header += [k for k in r if k not in header]
    return table(header, [[fmt(r.get(k, "")) for k in header] for r in rows])


def descriptions() -> dict[str, str]:
    """Each benchmark's docstring, first paragraph (empty if the suite cannot be imported)."""
    try:
        from benchmarks.suite import BENCHMARKS
    except ImportError:  # pragma: no cover - conf.py puts the clone first on sys.path
        return {}
    out = {}
    for name, fn in BENCHMARKS.items():
        doc = inspect.getdoc(fn) or ""
        out[name] = " ".join(doc.split("\n\n")[0].split())
    return out


def targets(data: dict) -> list[list[str]]:
    """One row per ``*meets*`` flag: the benchmark, the target values it is judged against
    (the ``target*`` keys of the same prefix) and met / missed."""
    rows = []
    for name, res in data.items():
        if name.startswith("_") or not isinstance(res, dict):
            continue
        for key, value in res.items():
            if "meets" not in key or not isinstance(value, bool):
                continue
            prefix, _, suffix = key.partition("meets")
            suffix = suffix.lstrip("_")
            goal = [
                f"{k} = {fmt(v)}"
                for k, v in res.items()
                if k.startswith(prefix + "target")
                and (suffix in ("", "target") or suffix in k)
                and not isinstance(v, dict | list)
            ]
            rows.append([name, key, "; ".join(goal), "met" if value else "**missed**"])
    return rows


def rst_lines(data: dict) -> list[str]:
    """The whole page body (after its title) for the parsed JSON `data`."""
    meta = data.get("_meta", {})
    lines = ["Run", "---", ""]
    rows = [[META_LABELS.get(k, k), fmt(v)] for k, v in meta.items()]
    lines += table(["field", "value"], rows)
    goal = targets(data)
    if goal:
        lines += ["Targets", "-------", ""]
        lines += table(["benchmark", "flag", "target", "this run"], goal)
        # cell() escapes the bold markers; restore them for "missed"
        lines = [ln.replace(r"\*\*missed\*\*", "**missed**") for ln in lines]
    docs = descriptions()
    for name, res in data.items():
        if name.startswith("_") or not isinstance(res, dict):
            continue
        title = f"``{name}``"
        lines += [title, "-" * len(title), ""]
        if docs.get(name):
            lines += [cell(docs[name]), ""]
        scalars, tables = flatten(res)
        if scalars:
            lines += table(["result", "value"], [[k, fmt(v)] for k, v in scalars])
        for key, rows_ in tables:
            lines += [f"``{key}``:", ""]
            lines += row_table(rows_)
    return lines
