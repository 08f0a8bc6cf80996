"""Who may talk to the workbench server: same-origin pages, and with a token off loopback.

viser serves its page and its websocket from one ``websockets`` server whose
``process_request`` hook (``viser/infra/_infra.py``) sees every HTTP request and
every websocket handshake. :func:`start_server` builds the ``ViserServer`` with
that hook wrapped by :meth:`RequestGuard.check`, which refuses (HTTP 403):

- an ``Origin`` header that is not the page's own (``http(s)://<Host>``): another
  site's page cannot open the websocket or fetch from it (browsers always send
  ``Origin`` on websocket handshakes);
- on a loopback bind, a ``Host`` that is not a loopback name (DNS rebinding);
- when a token is set (any non-loopback ``--host``), a request without it: the
  page is opened as ``/?token=T``; that answer sets a same-site, HTTP-only cookie,
  which the browser sends with the websocket handshake (the viser client drops
  the query when it builds the websocket URL).
"""

from __future__ import annotations

import contextlib
import hmac
import http
import ipaddress
import secrets
import sys
import threading
from collections.abc import Iterator
from typing import Any
from urllib.parse import parse_qs, urlsplit

LOOPBACK_NAMES = ("localhost", "localhost.localdomain", "ip6-localhost")
_patch_lock = threading.Lock()


def is_loopback(host: str) -> bool:
    """True for ``127.0.0.0/8``, ``::1`` and the usual names for them."""
    h = host.strip().strip("[]").lower()
    if h in LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(h).is_loopback
    except ValueError:
        return False


def new_token() -> str:
    return secrets.token_urlsafe(24)


def _host_name(host_header: str) -> str:
    """``"[::1]:8080"`` -> ``"::1"``, ``"a.b:80"`` -> ``"a.b"``."""
    h = host_header.strip()
    if h.startswith("["):
        return h[1:h.find("]")] if "]" in h else h
    return h.rsplit(":", 1)[0] if h.count(":") == 1 else h


class RequestGuard:
    """The checks of one server (see the module docstring)."""

    def __init__(self, host: str, token: str | None = None) -> None:
        self.loopback_only = is_loopback(host)
        self.token = token
        self.refused: list[tuple[str, str]] = []  # (reason, path), newest last
        self._lock = threading.Lock()

    def cookie_name(self, host_header: str) -> str:
        port = host_header.rsplit(":", 1)[-1] if ":" in host_header else "80"
        return f"hawheel_token_{port if port.isdigit() else 'x'}"

    def _token_of(self, request: Any) -> tuple[str | None, bool]:
        """(token sent, whether it came in the query)."""
        q = parse_qs(urlsplit(request.path).query).get("token")
        if q:
            return q[0], True
        name = self.cookie_name(request.headers.get("Host", ""))
        for header in request.headers.get_all("Cookie"):
            for part in header.split(";"):
                k, _, v = part.strip().partition("=")
                if k == name:
                    return v, False
        return None, False

    def reason(self, request: Any) -> str | None:
        """Why ``request`` is refused, or None."""
        headers = request.headers
        host = headers.get("Host", "")
        if self.loopback_only and not is_loopback(_host_name(host)):
            return f"Host {host!r} is not this machine's loopback name"
        origin = headers.get("Origin")
        if origin is not None and origin.lower() not in (f"http://{host}".lower(),
                                                         f"https://{host}".lower()):
            return f"foreign Origin {origin!r}"
        if self.token is not None:
            got, _ = self._token_of(request)
            if got is None or not hmac.compare_digest(got.encode(), self.token.encode()):
                return "missing or wrong token (open the URL with ?token= printed at start)"
        return None

    def check(self, connection: Any, request: Any) -> Any | None:
        """``process_request`` hook: a 403 response, or None to go on."""
        from websockets.datastructures import Headers
        from websockets.http11 import Response

        why = self.reason(request)
        if why is None:
            return None
        with self._lock:
            self.refused.append((why, request.path.partition("?")[0]))
            del self.refused[:-100]
        print(f"hawheel-workbench: refused {request.path.partition('?')[0]!r}: {why}",
              file=sys.stderr, flush=True)
        body = f"403 Forbidden: {why}\n".encode()
        return Response(http.HTTPStatus.FORBIDDEN.value, "Forbidden",
                        Headers({"Content-Type": "text/plain; charset=utf-8",
                                 "Content-Length": str(len(body))}), body)

    def add_cookie(self, request: Any, response: Any) -> Any:
        """After a page request that carried the right token in its query: the cookie."""
        if self.token is None or response is None:
            return response
        got, in_query = self._token_of(request)
        if in_query and got is not None and hmac.compare_digest(got.encode(),
                                                                 self.token.encode()):
            name = self.cookie_name(request.headers.get("Host", ""))
            response.headers["Set-Cookie"] = (f"{name}={self.token}; Path=/; HttpOnly; "
                                              f"SameSite=Strict")
        return response

    def wrap(self, inner: Any) -> Any:
        def process_request(connection: Any, request: Any) -> Any:
            refused = self.check(connection, request)
            if refused is not None:
                return refused
            out = inner(connection, request) if inner is not None else None
            return self.add_cookie(request, out)

        return process_request


@contextlib.contextmanager
def _guarded_serve(guard: RequestGuard) -> Iterator[None]:
    """While viser starts its server: ``websockets.asyncio.server.serve`` with the
    guard in front of viser's own ``process_request``."""
    import websockets.asyncio.server as wss

    original = wss.serve

    def serve(*args: Any, **kwargs: Any) -> Any:
        kwargs["process_request"] = guard.wrap(kwargs.get("process_request"))
        return original(*args, **kwargs)

    with _patch_lock:
        wss.serve = serve  # type: ignore[misc, assignment]
        try:
            yield
        finally:
            wss.serve = original  # type: ignore[misc]


def start_server(host: str = "127.0.0.1", port: int = 8080,
                 token: str | None = None) -> tuple[Any, RequestGuard]:
    """A started ``viser.ViserServer`` whose every request passes the guard."""
    import viser

    guard = RequestGuard(host, token)
    with _guarded_serve(guard):
        server = viser.ViserServer(host=host, port=port, verbose=False)
    return server, guard
