"""Explicit, bounded caches of pure results.

A :class:`Memo` keeps what is costly to make again (a built NLP, a symbolic law, a matrix
exponential) under a key made of *values* that decide it completely, never of ``id()``: a
hit must return what a miss would have made, so that no answer depends on what the process
solved before. Every memo is named and registered, so that :func:`clear_memos` empties them
all (the tests compare a cold process with a warm one this way) and :func:`memo_sizes` shows
what they hold.

Rules for a memo's owner:

- the key holds everything the made value depends on (for a built solver: the structure of
  the problem, the method, the options, and every build-time choice such as the squarings of
  exact propagation);
- the value may pin the objects its key names (a model, an expression), so that they stay
  alive while the entry does;
- the size is bounded: the least recently used entry goes first.
"""

from __future__ import annotations

from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

from crane_ocp.errors import require_integer

__all__ = ["Memo", "clear_memos", "memo_sizes"]

V = TypeVar("V")

_REGISTRY: dict[str, Memo[object]] = {}


class Memo(Generic[V]):
    """A named, bounded, least-recently-used cache of values made by a pure function of the key.

    Parameters
    ----------
    name : str
        Unique name (shown by :func:`memo_sizes`).
    max_entries : int
        Entries kept, at least 1; the least recently used one is dropped first.

    Examples
    --------
    >>> squares = Memo("doctest.squares", max_entries=2)
    >>> squares.get_or_make(3, lambda: 9)
    9
    >>> squares.get_or_make(3, lambda: 0)  # a hit: the function is not called
    9
    >>> len(squares)
    1
    """

    def __init__(self, name: str, max_entries: int) -> None:
        self.name = name
        self.max_entries = require_integer("max_entries", max_entries, minimum=1)
        self._entries: OrderedDict[Hashable, V] = OrderedDict()
        _REGISTRY[name] = self  # type: ignore[assignment]

    def get(self, key: Hashable) -> V | None:
        """The value under ``key`` (now the most recently used), or ``None``.

        Parameters
        ----------
        key : hashable
            Values that decide the entry.
        """
        value = self._entries.get(key)
        if value is not None:
            self._entries.move_to_end(key)
        return value

    def put(self, key: Hashable, value: V) -> V:
        """Keep ``value`` under ``key``; returns ``value``.

        Parameters
        ----------
        key : hashable
            Values that decide the entry.
        value : object
            The value ``key`` decides.
        """
        self._entries[key] = value
        self._entries.move_to_end(key)
        while len(self._entries) > self.max_entries:
            self._entries.popitem(last=False)
        return value

    def get_or_make(self, key: Hashable, make: Callable[[], V]) -> V:
        """The value under ``key``, made by ``make()`` and kept on a miss.

        Parameters
        ----------
        key : hashable
            Values that decide the entry.
        make : callable
            Makes the value; called only on a miss.
        """
        value = self.get(key)
        if value is None:
            value = self.put(key, make())
        return value

    def clear(self) -> None:
        """Drop every entry."""
        self._entries.clear()

    def __len__(self) -> int:
        return len(self._entries)

    def __repr__(self) -> str:
        return f"Memo({self.name!r}, {len(self)}/{self.max_entries} entries)"


def clear_memos() -> None:
    """Empty every :class:`Memo` of the process (a cold start without a new process)."""
    for memo in _REGISTRY.values():
        memo.clear()


def memo_sizes() -> dict[str, int]:
    """Entries held by every registered :class:`Memo`, by name.

    Returns
    -------
    dict of str to int
    """
    return {name: len(memo) for name, memo in sorted(_REGISTRY.items())}
