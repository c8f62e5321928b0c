"""Free local ports, picked per run so that runs on one host never collide (two `hil run` at
once, a test suite beside another). A port found free is not reserved: another process could
take it before the run binds it, but Linux hands out `bind(0)` ports at random over ~28,000,
so two runs meet on one with odds of about one in ten thousand."""

import socket

from hil.errors import HilError

TRIES = 100


def free_udp_port(count: int = 1) -> int:
    """A first port such that it and the `count - 1` after it are free on this host now."""
    for _ in range(TRIES):
        first = _any_free(socket.SOCK_DGRAM)
        if first + count > 65536:
            continue
        if all(_free(socket.SOCK_DGRAM, port) for port in range(first, first + count)):
            return first
    raise HilError(f"no {count} consecutive free UDP ports found")


def free_tcp_ports(count: int) -> list[int]:
    """`count` distinct TCP ports free on 127.0.0.1 now."""
    ports: list[int] = []
    for _ in range(TRIES):
        if len(ports) == count:
            break
        port = _any_free(socket.SOCK_STREAM, "127.0.0.1")
        if port not in ports:
            ports.append(port)
    if len(ports) < count:
        raise HilError(f"no {count} free TCP ports found")
    return ports


def _any_free(kind: socket.SocketKind, host: str = "") -> int:
    with socket.socket(socket.AF_INET, kind) as probe:
        probe.bind((host, 0))
        port: int = probe.getsockname()[1]
    return port


def _free(kind: socket.SocketKind, port: int) -> bool:
    try:
        with socket.socket(socket.AF_INET, kind) as check:
            check.bind(("", port))
    except OSError:
        return False
    return True
