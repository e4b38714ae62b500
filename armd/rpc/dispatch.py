"""One JSON-RPC message in, its reply out: the piece both transports (Unix socket, WebSocket) share.

A transport hands over the raw text of one message and sends back whatever this returns; the
method table, the params, the errors and batches are therefore the same whichever way a client came.
"""

from __future__ import annotations

import asyncio
from typing import Any

from armd.rpc import jsonrpc
from armd.rpc.api import Methods, Session
from armd.rpc.jsonrpc import INVALID_REQUEST, RPCError


async def reply_to(methods: Methods, session: Session, message: bytes | str) -> Any | None:
    """The reply to one message (a request or a batch), or None when nothing needs a reply."""
    try:
        value = jsonrpc.parse(message.encode() if isinstance(message, str) else message)
    except RPCError as exc:
        return jsonrpc.error_response(None, exc)
    if isinstance(value, list):
        if not value:
            return jsonrpc.error_response(None, RPCError(INVALID_REQUEST, "invalid request: empty batch"))
        replies = await asyncio.gather(*(respond(methods, session, item) for item in value))
        answered = [reply for reply in replies if reply is not None]
        return answered or None
    return await respond(methods, session, value)


async def respond(methods: Methods, session: Session, value: Any) -> dict[str, Any] | None:
    """The response to one request value, or None for a notification."""
    try:
        request = jsonrpc.to_request(value)
    except RPCError as exc:
        return jsonrpc.error_response(jsonrpc.request_id_of(value), exc)
    try:
        result = await methods.call(request.method, request.params, session)
    except RPCError as exc:
        response = jsonrpc.error_response(request.id, exc)
    else:
        response = jsonrpc.result_response(request.id, result)
    return None if request.is_notification else response
