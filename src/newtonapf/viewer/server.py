"""The viser server: loopback by default, a clear refusal of a port in use."""

from __future__ import annotations

import ipaddress
import socket

from newtonapf.errors import InputError

try:
    import viser
except ImportError as exc:  # pragma: no cover - exercised only without the extra
    raise ImportError("newtonapf view needs viser: pip install 'newtonapf[viewer]'") from exc


def is_loopback(host: str) -> bool:
    """Whether ``host`` only accepts connections from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def check_port(host: str, port: int) -> None:
    """Refuse a port that cannot be bound on ``host``, before viser is started.

    viser itself moves on to the next free port silently; a user who asked for a port
    should instead hear that it is taken.

    Raises:
        InputError: ``--port`` out of range or in use, or ``--host`` unusable.
    """
    if isinstance(port, bool) or not 0 <= port <= 65535:
        raise InputError("--port", f"must be an integer in [0, 65535], got {port}")
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except socket.gaierror as exc:
        raise InputError("--host", f"cannot resolve {host!r} ({exc.strerror})") from None
    family, _, _, _, address = infos[0]
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind(address)
        except OSError as exc:
            raise InputError(
                "--port", f"{host}:{port} is not free ({exc.strerror}); pick another --port"
            ) from None


def start_server(host: str = "127.0.0.1", port: int = 8080) -> viser.ViserServer:
    """A viser server bound to exactly ``host:port`` (0: a free port).

    Raises:
        InputError: When the port is taken (also when it is taken between the check and
            the bind, which viser would otherwise answer with another port).
    """
    check_port(host, port)
    server = viser.ViserServer(host=host, port=port, label="newtonapf", verbose=False)
    if port and server.get_port() != port:
        got = server.get_port()
        server.stop()
        raise InputError("--port", f"{host}:{port} is not free (viser found {got}); pick another")
    return server


def url(server: viser.ViserServer, host: str) -> str:
    """The address a browser on this machine opens."""
    shown = "127.0.0.1" if host in ("0.0.0.0", "::", "") else host
    if ":" in shown:
        shown = f"[{shown}]"
    return f"http://{shown}:{server.get_port()}/"
