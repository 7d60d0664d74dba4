"""Objects that hold an open resource: ``with obj:`` closes it, one protocol for them all."""

from __future__ import annotations

from typing import Self

__all__ = ["Closing"]


class Closing:
    """Base of a class with a :meth:`close`: used in a ``with`` block, it is closed on the way out.

    The ``with`` statement gives the object itself, so ``with Reader(path) as r:`` needs no
    wrapper; a subclass defines :meth:`close` and need not repeat the two methods.

    Example:
        >>> class Tap(Closing):
        ...     def close(self) -> None:
        ...         print("closed")
        >>> with Tap() as tap:
        ...     isinstance(tap, Tap)
        True
        closed
    """

    def close(self) -> None:
        """Release what the object holds (each subclass says what)."""
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
