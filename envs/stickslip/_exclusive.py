"""One thread at a time per environment object.

The environments are not thread-safe: an env (single, vector, SB3) used from a second thread while
a call of the first is running raises RuntimeError at once, before touching any state, with the
same message the engine (``_native.EnvBatch``) gives. The same thread may nest calls (a wrapper
calling its own methods).
"""

from __future__ import annotations

import functools
import threading
from collections.abc import Callable
from typing import Any, TypeVar

F = TypeVar("F", bound=Callable[..., Any])

_LOCK = threading.Lock()
_OWNERS: dict[int, tuple[int, int]] = {}  # id(object) -> (thread ident, nesting depth)


def not_shared(obj: object) -> RuntimeError:
    """The error for ``obj`` used by a second thread."""
    return RuntimeError(
        f"this {type(obj).__name__} is in use by another thread: an env is not shared between threads "
        "(it is not thread-safe: give each thread its own env, or step many at once with the vector env)"
    )


def exclusive(method: F) -> F:
    """Decorate a method: a call while another thread is inside one of the object's decorated
    methods raises :func:`not_shared`'s RuntimeError (never blocks)."""

    @functools.wraps(method)
    def wrapper(self: Any, *args: Any, **kwargs: Any) -> Any:
        key, me = id(self), threading.get_ident()
        with _LOCK:
            owner, depth = _OWNERS.get(key, (me, 0))
            if owner != me:
                raise not_shared(self)
            _OWNERS[key] = (me, depth + 1)
        try:
            return method(self, *args, **kwargs)
        finally:
            with _LOCK:
                if depth == 0:
                    del _OWNERS[key]
                else:
                    _OWNERS[key] = (me, depth)

    return wrapper  # type: ignore[return-value]
