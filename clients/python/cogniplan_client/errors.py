"""Server errors as Python exceptions, the same for the gRPC and the HTTP clients.

The server has a few error kinds (``src/service/error.rs``); each maps to one exception class:

==================  ==================  ==========  =========================================
exception           gRPC code           HTTP        when
==================  ==================  ==========  =========================================
InvalidArgument     INVALID_ARGUMENT,   400 / 413   bad input; ``.field`` names the field
                    OUT_OF_RANGE                    (413 / OUT_OF_RANGE: the request is too large)
NotFound            NOT_FOUND           404         unknown or expired session
Overloaded          RESOURCE_EXHAUSTED  429         workers busy and queue full, or too many
                                                    sessions; retry later
DeadlineExceeded    DEADLINE_EXCEEDED   504 / 408   the request's deadline passed (408: its body
                                                    stopped arriving)
Unavailable         UNAVAILABLE         503         a missing part (e.g. the generator model)
ServerUnreachable   UNAVAILABLE         --          nothing answers at the address (also a
                                                    ``ConnectionError``)
InternalError       INTERNAL            500         a bug in the server
ClientClosed        --                  --          a call on a client after its ``close()``
                                                    (also a ``RuntimeError``)
==================  ==================  ==========  =========================================

``str(e)`` is ``"field: message"`` for validation errors and the message otherwise; ``e.message``
is the server's message (over gRPC the server sends ``"field: message"`` as one string, which is
split into ``.field`` and ``.message`` here, and the kind's prefix such as ``"unavailable: "`` is
dropped, so both transports give the same values). Arguments that cannot even be sent (an integer
outside its wire type, a cell value gRPC cannot carry) raise :class:`InvalidArgument` naming the
field before anything is sent, on every client alike.
"""

from __future__ import annotations

import re
from typing import Any

__all__ = [
    "CogniplanError",
    "InvalidArgument",
    "NotFound",
    "Overloaded",
    "DeadlineExceeded",
    "Unavailable",
    "ServerUnreachable",
    "InternalError",
    "ClientClosed",
    "from_grpc",
    "from_http",
]


class CogniplanError(Exception):
    """Any error the cogniplan server answered (or a failure to reach it)."""

    #: The server's error kind: "invalid", "overloaded", "deadline", "no_session", "unavailable",
    #: "internal", "too_large", or "unreachable" / "unknown" on the client side.
    kind: str = "unknown"

    def __init__(
        self,
        message: str,
        *,
        field: str | None = None,
        kind: str | None = None,
        http_status: int | None = None,
        grpc_code: Any = None,
    ) -> None:
        self.message = message
        self.field = field
        if kind is not None:
            self.kind = kind
        self.http_status = http_status
        self.grpc_code = grpc_code
        super().__init__(f"{field}: {message}" if field else message)


class InvalidArgument(CogniplanError, ValueError):
    """The request is malformed or out of range; ``field`` names the offending field."""

    kind = "invalid"


class NotFound(CogniplanError, LookupError):
    """The session does not exist (never created, closed, or expired)."""

    kind = "no_session"


class Overloaded(CogniplanError):
    """The server refused the request for lack of capacity; retry later."""

    kind = "overloaded"


class DeadlineExceeded(CogniplanError, TimeoutError):
    """The request's deadline (server side or client side) passed before it finished."""

    kind = "deadline"


class Unavailable(CogniplanError):
    """The server lacks a part the request needs (e.g. the generator model: see ``/readyz``)."""

    kind = "unavailable"


class ServerUnreachable(Unavailable, ConnectionError):
    """No cogniplan server answers at the address (not running, wrong port, network down)."""

    kind = "unreachable"


class InternalError(CogniplanError):
    """A failure inside the server."""

    kind = "internal"


class ClientClosed(CogniplanError, RuntimeError):
    """The client (or the environment owning it) was closed; make a new one."""

    kind = "closed"


_BY_KIND: dict[str, type[CogniplanError]] = {
    "invalid": InvalidArgument,
    "too_large": InvalidArgument,
    "no_session": NotFound,
    "overloaded": Overloaded,
    "deadline": DeadlineExceeded,
    "unavailable": Unavailable,
    "internal": InternalError,
}

_BY_HTTP: dict[int, type[CogniplanError]] = {
    400: InvalidArgument,
    413: InvalidArgument,
    404: NotFound,
    429: Overloaded,
    503: Unavailable,
    504: DeadlineExceeded,
    408: DeadlineExceeded,
    500: InternalError,
}

# A field name as the server writes them: "grid.data", "grid.data[3]", "pose", "n_predictions".
_FIELD = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*(?:\.[A-Za-z_][A-Za-z0-9_]*|\[\d+\])*): (.*)$", re.S)


def from_http(status: int, body: Any, text: str = "") -> CogniplanError:
    """The exception for an HTTP error response (``body`` the decoded JSON, if any)."""
    if isinstance(body, dict) and "message" in body:
        kind = str(body.get("error", ""))
        cls = _BY_KIND.get(kind) or _BY_HTTP.get(status, CogniplanError)
        field = body.get("field")
        return cls(str(body["message"]), field=field, kind=kind or None, http_status=status)
    cls = _BY_HTTP.get(status, CogniplanError)
    msg = text.strip() or f"HTTP {status}"
    return cls(f"HTTP {status}: {msg}", http_status=status)


def from_grpc(err: Any, target: str = "") -> CogniplanError:
    """The exception for a ``grpc.RpcError`` (``target`` names the server in connection errors)."""
    import grpc

    code = err.code() if hasattr(err, "code") else None
    details = (err.details() if hasattr(err, "details") else None) or str(err)
    if code == grpc.StatusCode.INVALID_ARGUMENT:
        m = _FIELD.match(details)
        if m:
            return InvalidArgument(m.group(2), field=m.group(1), grpc_code=code)
        return InvalidArgument(details, grpc_code=code)
    if code == grpc.StatusCode.NOT_FOUND:
        return NotFound(details, grpc_code=code)
    if code == grpc.StatusCode.RESOURCE_EXHAUSTED:
        if details.startswith("server overloaded: "):
            return Overloaded(details.removeprefix("server overloaded: "), grpc_code=code)
        # gRPC's own message-size limits also answer RESOURCE_EXHAUSTED.
        return InvalidArgument(details, grpc_code=code, kind="too_large")
    if code == grpc.StatusCode.OUT_OF_RANGE:
        # tonic answers a message over the server's max_body_bytes with OUT_OF_RANGE ("decoded
        # message length too large"); HTTP answers 413 "too_large". Both are the caller's fault.
        kind = "too_large" if "too large" in details else "invalid"
        return InvalidArgument(details, grpc_code=code, kind=kind)
    if code == grpc.StatusCode.DEADLINE_EXCEEDED:
        return DeadlineExceeded(details, grpc_code=code)
    if code == grpc.StatusCode.UNAVAILABLE:
        # The server's own UNAVAILABLE messages start with "unavailable: " (ServiceError's
        # Display); anything else is the transport failing to reach it.
        if details.startswith("unavailable: "):
            return Unavailable(details.removeprefix("unavailable: "), grpc_code=code)
        where = f" at {target}" if target else ""
        return ServerUnreachable(
            f"cannot reach the cogniplan gRPC server{where}: {details}", grpc_code=code
        )
    if code == grpc.StatusCode.INTERNAL:
        return InternalError(details.removeprefix("internal error: "), grpc_code=code)
    name = code.name if code is not None else "UNKNOWN"
    return CogniplanError(f"{name}: {details}", grpc_code=code)
