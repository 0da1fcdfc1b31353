"""The optional parts of the applications and the packages each needs (the extras of
pyproject.toml); `require_extra` raises `MissingExtraError` naming the extra to install."""

from __future__ import annotations

from importlib.util import find_spec

from ..exceptions import MissingExtraError

#: extra -> the top-level modules it installs (`dask[distributed]` installs `distributed`).
EXTRAS: dict[str, tuple[str, ...]] = {
    "sweep": ("dask", "distributed", "pyarrow", "pandas"),
}


def _installed(module: str) -> bool:
    try:
        return find_spec(module) is not None
    except ImportError:  # an import hook that refuses the name, a broken parent package
        return False


def require_extra(extra: str, what: str) -> None:
    """`MissingExtraError` unless every module of `extra` can be found (without importing
    them); `what` names the part that needs them (the error's first words)."""
    missing = [m for m in EXTRAS[extra] if not _installed(m)]
    if missing:
        raise MissingExtraError(what, extra, "no module named " + ", ".join(map(repr, missing)))
