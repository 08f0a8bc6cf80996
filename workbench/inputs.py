"""Server-side checks on what a browser sends for a GUI input.

The browser's widgets limit what a user can pick, but a client can send any value
over the websocket. :func:`guard_choice` makes a dropdown keep only one of its own
options: a value outside them is refused (the client is told) and the value in
force before it is put back, before any other callback of the handle runs
(viser awaits ``async`` callbacks in order on its loop, before it hands the plain
ones to its thread pool). Code that uses a choice later still checks it with
:func:`choice_value`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

Refused = Callable[[Any, str, str], None]


def guard_choice(handle: Any, refused: Refused) -> Any:
    """Keep ``handle.value`` one of ``handle.options``; returns the handle."""
    last = {"good": handle.value}

    async def check(event: Any) -> None:
        value = handle.value
        options = tuple(handle.options)
        if value in options:
            last["good"] = value
            return
        back = last["good"] if last["good"] in options else options[0]
        handle.value = back
        shown = value if isinstance(value, str) and len(value) <= 80 else "(a long value)"
        refused(getattr(event, "client", None), f"Refused: {handle.label}",
                f"{shown!r} is not one of the choices; kept {back!r}.")

    handle.on_update(check)
    return handle


def choice_value(handle: Any, default: str | None = None) -> str | None:
    """``handle.value`` if it is one of its options, else ``default``."""
    value = handle.value
    return value if value in tuple(handle.options) else default
