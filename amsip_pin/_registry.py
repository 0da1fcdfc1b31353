"""A name -> object registry for the package's interchangeable parts (control laws,
predictors, scenarios): one place per family where its names live."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Generic, TypeVar

from .exceptions import SettingError

T = TypeVar("T")


class Registry(Generic[T]):
    """Objects by name, in registration order; a lookup of an unknown name is a
    `SettingError` naming `setting` and listing the registered names.

    Args:
        setting: The name of the setting that selects an entry (e.g. "controller").
    """

    def __init__(self, setting: str):
        self.setting = setting
        self._items: dict[str, T] = {}

    def add(self, name: str, item: T) -> T:
        """Register `item` as `name` (a new name)."""
        if not isinstance(name, str) or not name or name in self._items:
            raise SettingError(f"{self.setting} name", name, "a new, non-empty name (not "
                               + " | ".join(self._items) + ")")  # fmt: skip
        self._items[name] = item
        return item

    def remove(self, name: str) -> None:
        """Forget `name` (registered entries of tests and notebooks)."""
        self._items.pop(self.check(name))

    def check(self, name: object) -> str:
        """`name` if it is registered (else SettingError listing the names)."""
        if not isinstance(name, str) or name not in self._items:
            raise SettingError(self.setting, name, " | ".join(self._items))
        return name

    def __getitem__(self, name: object) -> T:
        return self._items[self.check(name)]

    def names(self) -> tuple[str, ...]:
        """Every registered name, in registration order."""
        return tuple(self._items)

    def __iter__(self) -> Iterator[str]:
        return iter(self._items)

    def __contains__(self, name: object) -> bool:
        return name in self._items
