"""Where a live Rerun viewer is: its URL, its address, a probe of its port, a server's address.

What ``samara drop --connect`` and ``--serve`` are checked with before the drop, so that a viewer
that is not there, or a port already taken, is said in one line instead of in Rerun's own logs.
"""
from __future__ import annotations

import os
import socket
from urllib.parse import urlsplit

import rerun as rr

#: where a Rerun viewer listens by default (``rerun`` started with no arguments)
DEFAULT_VIEWER_URL = "rerun+http://127.0.0.1:9876/proxy"
#: the port of Rerun's gRPC server by default, and of a URL that names none
DEFAULT_PORT = 9876
#: seconds the probe of a viewer's port waits for an answer
PROBE_TIMEOUT_S = 1.0

def viewer_url(text: str) -> str:
    """The gRPC URL of a viewer: a port number alone is ``rerun+http://127.0.0.1:PORT/proxy``
    (as ``rerun --connect PORT`` reads it); anything else must be a URL that Rerun accepts
    (``rerun+http://HOST:PORT/proxy``, ``rerun+https://``, ``rerun://``). ValueError naming what
    is wrong."""
    text = str(text).strip()
    if not text:
        raise ValueError("the URL is empty")
    if text.isdigit():
        port = int(text)
        if not 1 <= port <= 65535:
            raise ValueError(f"a port is a number from 1 to 65535, got {text}")
        return f"rerun+http://127.0.0.1:{port}/proxy"
    try:
        rr.GrpcSink(text)                # Rerun's own parser: the scheme, the host, /proxy
    except Exception as e:  # noqa: BLE001 - the bindings raise RuntimeError; any is a bad URL
        why = " ".join(str(e).split())
        raise ValueError(f"{why} (give rerun+http://HOST:PORT/proxy or a port)") from None
    return text


def viewer_address(url: str) -> tuple[str, int]:
    """(host, port) of a viewer's URL (:func:`viewer_url`); Rerun's port where it names none."""
    parts = urlsplit(url)
    try:
        port = parts.port
    except ValueError:
        port = None
    return parts.hostname or "127.0.0.1", port or DEFAULT_PORT


def probe_viewer(url: str, timeout: float = PROBE_TIMEOUT_S) -> str | None:
    """None when something accepts a TCP connection on the viewer's port, else why not (one
    phrase: 'connection refused', 'no answer within 1 s', ...)."""
    host, port = viewer_address(url)
    try:
        with socket.create_connection((host, port), timeout=timeout):
            return None
    except socket.timeout:
        return f"no answer within {timeout:g} s"
    except socket.gaierror as e:
        return f"the host {host} is not known ({e.strerror or e})"
    except OSError as e:
        return (e.strerror or str(e) or type(e).__name__).lower()


def serve_address(text: str) -> tuple[str, int]:
    """(bind address, port) of ``PORT``, ``HOST:PORT`` or ``[IPv6]:PORT``; the address is
    127.0.0.1 unless given (this machine only: give 0.0.0.0 to listen on every interface).
    ValueError naming what is wrong."""
    text = str(text).strip()
    host, sep, port = text.rpartition(":")
    if not sep:
        host, port = "127.0.0.1", text
    host = host.strip("[]") or "127.0.0.1"
    if not port.isdigit() or not 1 <= int(port) <= 65535:
        raise ValueError(f"expected PORT or HOST:PORT with a port from 1 to 65535, got {text!r}")
    return host, int(port)


def check_serve_address(host: str, port: int) -> None:
    """Raise an OSError (one line naming the address) unless a server can listen on host:port
    now (Rerun's server only logs a failure to listen, so it is tried here first)."""
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    try:
        with socket.socket(family, socket.SOCK_STREAM) as s:
            if os.name != "nt":
                s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as the server binds
            s.bind((host, port))
    except OSError as e:
        why = (e.strerror or str(e)).lower()
        raise type(e)(f"cannot listen on {host}:{port}: {why}") from None


def _local_url(host: str, port: int) -> str:
    """The URL this machine reaches a server bound to host:port by."""
    if host in ("0.0.0.0", "", "::"):
        host = "127.0.0.1" if host != "::" else "::1"
    return f"rerun+http://[{host}]:{port}/proxy" if ":" in host else \
        f"rerun+http://{host}:{port}/proxy"


__all__ = ["DEFAULT_PORT", "DEFAULT_VIEWER_URL", "PROBE_TIMEOUT_S", "check_serve_address",
           "probe_viewer", "serve_address", "viewer_address", "viewer_url"]
