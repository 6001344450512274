"""Zenoh sessions of a fleet run: peer mode, explicit endpoints, no scouting.

The world listens on one TCP endpoint on loopback (or the given one) and every agent
connects to it (a star: each message crosses one link). Multicast and gossip scouting are
off, so a session talks only to the endpoints it was given, and an agent listens on
nothing. Sessions are context managers; leaving the ``with`` block closes them (and
drops their liveliness tokens, which is how the others learn that a process ended).
"""

from __future__ import annotations

import json
import socket
from typing import Any

from auvdmpc.fleet.protocol import validate_fleet_name

__all__ = ["free_tcp_endpoint", "open_session", "parse_endpoint", "validate_fleet_name"]


def parse_endpoint(text: str) -> str:
    """A Zenoh TCP endpoint ``tcp/HOST:PORT``.

    Raises
    ------
    ValueError
        For anything else (names the argument, the value and what was expected).
    """
    proto, _, rest = text.partition("/")
    host, _, port = rest.rpartition(":")
    if proto != "tcp" or not host or not port.isdigit() or not 0 < int(port) < 65536:
        raise ValueError(f"endpoint: expected tcp/HOST:PORT with a port 1-65535, got {text!r}")
    return text


def free_tcp_endpoint(host: str = "127.0.0.1") -> str:
    """``tcp/HOST:PORT`` with a port the OS reports free now (for tests and ``fleet``)."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        port = sock.getsockname()[1]
    return f"tcp/{host}:{port}"


def session_config(listen: list[str], connect: list[str]) -> Any:
    """A peer-mode zenoh.Config with exactly these endpoints and no scouting."""
    import zenoh

    cfg = zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("scouting/gossip/enabled", "false")
    return cfg


def open_session(*, listen: list[str] | None = None, connect: list[str] | None = None) -> Any:
    """Open a zenoh.Session (use it as a context manager: ``with open_session(...) as s``)."""
    import zenoh

    return zenoh.open(session_config(list(listen or []), list(connect or [])))
