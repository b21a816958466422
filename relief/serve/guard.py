"""What keeps a web app on the user's machine the user's own: an ASGI middleware.

A server bound to 127.0.0.1 is still reachable from every web page the user's browser
opens. Three rules stop those pages:

- **Host**: a request must name this server (127.0.0.1, localhost, [::1] or the ``--host``
  it was given; any host when bound to all interfaces). A page on another site that makes
  its own name resolve to 127.0.0.1 (DNS rebinding) sends its own name here and is refused.
- **Same origin**: a request that changes something (any method but GET and HEAD), and any
  request to ``/api/``, is refused when the browser says it comes from another site
  (``Sec-Fetch-Site: cross-site`` or ``same-site``) or names another origin (``Origin``). A
  client that sends neither (curl, scripts) is not a browser page and is let through.
- **Body size**: a request body is counted while it streams in, whatever its
  ``Content-Length`` says (a chunked upload has none); past the limit the request is
  answered 413 and the rest is not read.
"""

from __future__ import annotations

import json
from urllib.parse import urlsplit

LOCAL_NAMES = ("127.0.0.1", "localhost", "::1")
ALL_INTERFACES = ("0.0.0.0", "::", "")
# A form's other fields (settings, a mask's headers) around the photo.
FORM_MARGIN_BYTES = 1024 * 1024


def host_name(value: str) -> str:
    """The name in a ``Host`` header or an origin's netloc, without port or IPv6 brackets.

    >>> host_name("[::1]:7860"), host_name("LocalHost:80"), host_name("127.0.0.1")
    ('::1', 'localhost', '127.0.0.1')
    """
    value = value.strip().lower()
    if value.startswith("["):
        return value[1:value.find("]")] if "]" in value else value
    return value.rsplit(":", 1)[0] if value.count(":") == 1 else value


class Guard:
    """Wrap an ASGI ``app``; ``host``: the address the server is bound to."""

    def __init__(self, app, *, host: str, max_upload_bytes: int):
        self.app, self.max_upload_bytes = app, max_upload_bytes
        self.max_body_bytes = max_upload_bytes + FORM_MARGIN_BYTES
        self.any_host = host in ALL_INTERFACES
        self.hosts = {host_name(name) for name in (*LOCAL_NAMES, host)}

    async def __call__(self, scope, receive, send):
        if scope["type"] != "http":
            return await self.app(scope, receive, send)
        headers = {name.decode("latin-1").lower(): value.decode("latin-1") for name, value in scope["headers"]}
        host = headers.get("host", "")
        if not self.any_host and host_name(host) not in self.hosts:
            return await _refuse(send, 421, f"this server answers to {', '.join(sorted(self.hosts))}, "
                                            f"not to {host_name(host) or 'no host'}; open it by that address")
        changes = scope["method"] not in ("GET", "HEAD")
        if (changes or scope["path"].startswith("/api/")) and not _same_origin(headers, host):
            return await _refuse(send, 403, "refused: the request comes from another web site; use the page this "
                                            "server serves")
        received, over, started = 0, False, False

        async def counted():
            nonlocal received, over
            message = await receive()
            if message["type"] == "http.request":
                received += len(message.get("body", b""))
                if received > self.max_body_bytes:
                    over = True
                    return {"type": "http.disconnect"}  # the app stops reading; this layer answers
            return message

        async def watched(message):
            nonlocal started
            if over and not started:
                return  # the app's answer to a cut-off body is replaced by this layer's 413
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, watched)
        except Exception:
            if not over or started:
                raise
        if over and not started:
            await _refuse(send, 413, f"the upload is larger than the limit of {self.max_upload_bytes / 1e6:.0f} MB; "
                                     "send a smaller photo")


def _same_origin(headers: dict, host: str) -> bool:
    site = headers.get("sec-fetch-site")
    if site is not None and site not in ("same-origin", "none"):
        return False
    origin = headers.get("origin")
    if origin is None:
        return True
    return origin != "null" and urlsplit(origin).netloc.lower() == host.strip().lower()


async def _refuse(send, status: int, message: str) -> None:
    body = json.dumps({"error": message}).encode()
    await send({"type": "http.response.start", "status": status,
                "headers": [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]})
    await send({"type": "http.response.body", "body": body})
