"""What the deployment's UDP processes share: sockets, the command line, orderly shutdown.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import argparse
import signal
import socket
import sys
import threading
from collections.abc import Callable, Iterator
from pathlib import Path

from marlax.errors import MarlaxError


def bind_udp(host: str, port: int, where: str) -> socket.socket:
    """A non-blocking UDP socket bound to ``(host, port)``; a :class:`MarlaxError` naming ``where``."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        sock.bind((host, port))
    except OSError as error:
        sock.close()
        raise MarlaxError(f"{where}: cannot bind UDP {host}:{port}: {error.strerror}") from None
    sock.setblocking(False)
    return sock


def send_socket() -> socket.socket:
    """An unbound UDP socket for sending (the OS picks its port on first send)."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sock.setblocking(False)
    return sock


def drain(sock: socket.socket, limit: int = 1024) -> Iterator[tuple[bytes, tuple[str, int]]]:
    """Every datagram waiting on the non-blocking ``sock`` (at most ``limit``), oldest first."""
    for _ in range(limit):
        try:
            yield sock.recvfrom(65535)
        except (BlockingIOError, InterruptedError):
            return
        except ConnectionRefusedError:
            # A previous send hit a closed port (reported on the next call on Linux); not ours to act on.
            continue


def main_for(part: str, run: Callable[..., object], argv: list[str] | None = None) -> int:
    """``python -m marlax.deploy.PART --config FLEET.yaml``: load the fleet, run until SIGTERM or SIGINT.

    A bad fleet file prints its one-line error and exits with status 2.
    """
    from marlax.deploy import fleet as fleet_file

    parser = argparse.ArgumentParser(prog=f"python -m marlax.deploy.{part}", description=run.__doc__)
    parser.add_argument("--config", required=True, type=Path, help="the fleet file (YAML)")
    args = parser.parse_args(argv)
    stop = threading.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        signal.signal(signum, lambda *_: stop.set())
    try:
        run(fleet_file.load(args.config), stop_event=stop)
    except MarlaxError as error:
        print(f"error: {error}", file=sys.stderr, flush=True)
        return 2
    return 0
