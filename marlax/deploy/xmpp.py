"""The XMPP server the agents talk through: a Prosody of our own, or one that already runs.

:class:`ProsodyServer` runs a private ``prosody`` for the demo and the tests. It
writes a generated config into a temporary folder (client connections on
127.0.0.1 only, on a free port; server-to-server and HTTP off; data, pid and
log files in that folder), makes a small certificate authority and a server
certificate for the domain there (``ca_file`` is what agents verify against),
creates the accounts it is given with ``prosodyctl register``, starts
``prosody`` as a child process and waits until the port accepts connections.
:meth:`ProsodyServer.restart` stops and starts it on the same port with the
same accounts (the fault test); :meth:`ProsodyServer.stop` ends it within a
bounded time.

:func:`join` names an XMPP server that already runs (``--xmpp HOST:PORT``),
after checking that it accepts connections.

This module runs on the robots: it imports neither JAX nor anything that does.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import shutil
import signal
import socket
import subprocess
import tempfile
import time
from collections.abc import Mapping
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from marlax.errors import MarlaxError

if TYPE_CHECKING:
    from marlax.deploy.fleet import Fleet

LOOPBACK = "127.0.0.1"
INSTALL_HINT = "run scripts/install_system_packages.sh (as root it installs Prosody with apt-get)"


@dataclass(frozen=True)
class XmppAddress:
    """Where agents connect: TCP ``host``:``port``, the XMPP ``domain`` of their JIDs, and the CA
    file to verify the server's certificate against (``None``: not verified, demo only)."""

    host: str
    port: int
    domain: str = "localhost"
    ca_file: Path | None = None


def parse_address(text: str) -> tuple[str, int]:
    """``"HOST:PORT"`` (``"[::1]:5222"`` for IPv6) as ``(host, port)``; a :class:`MarlaxError` otherwise."""
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or not 1 <= int(port) <= 65535:
        raise MarlaxError(f"--xmpp: must be HOST:PORT with a port 1-65535, got {text!r}")
    return host, int(port)


def with_xmpp(fleet: Fleet, address: str | None) -> Fleet:
    """``fleet`` with its XMPP server replaced by ``address`` (``"HOST:PORT"``); unchanged for ``None``."""
    if address is None:
        return fleet
    host, port = parse_address(address)
    return replace(fleet, xmpp=replace(fleet.xmpp, host=host, port=port))


def fleet_accounts(fleet: Fleet) -> dict[str, str]:
    """The XMPP accounts of ``fleet`` (user name -> password, read from the secrets), for a private server.

    Every JID must be on the fleet's XMPP domain.
    """
    from marlax.deploy.fleet import read_secret

    accounts = {}
    entries = [("broker", fleet.broker.jid, fleet.broker.password)]
    entries += [(f"robot {r.name}", r.jid, r.password) for r in fleet.robots]
    for where, jid, secret in entries:
        user, _, domain = jid.partition("@")
        if domain.lower() != fleet.xmpp.domain.lower():
            raise MarlaxError(f"xmpp: the {where}'s JID {jid} is not on the domain {fleet.xmpp.domain}")
        accounts[user] = read_secret(secret, fleet.base_dir).decode()
    return accounts


def wait_accepts(host: str, port: int, timeout_s: float) -> bool:
    """``True`` once a TCP connection to ``(host, port)`` succeeds, ``False`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            with socket.create_connection((host, port), timeout=min(1.0, max(timeout_s, 0.05))):
                return True
        except OSError:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.05)


def join(
    host: str, port: int, domain: str = "localhost", ca_file: Path | None = None, timeout_s: float = 5.0
) -> XmppAddress:
    """An existing XMPP server at ``host``:``port``; a :class:`MarlaxError` if it does not accept
    connections within ``timeout_s``."""
    if not wait_accepts(host, port, timeout_s):
        raise MarlaxError(f"--xmpp: no XMPP server accepts connections at {host}:{port}")
    return XmppAddress(host, port, domain, ca_file)


def find_prosody() -> tuple[str, str]:
    """The paths of ``prosody`` and ``prosodyctl``; a :class:`MarlaxError` saying how to install them."""
    prosody, prosodyctl = shutil.which("prosody"), shutil.which("prosodyctl")
    if prosody is None or prosodyctl is None:
        raise MarlaxError(f"xmpp: the Prosody XMPP server is not installed; {INSTALL_HINT}")
    return prosody, prosodyctl


def free_tcp_port(host: str = LOOPBACK) -> int:
    """A TCP port on ``host`` that the OS reports free."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as sock:
        sock.bind((host, 0))
        return sock.getsockname()[1]


def _lua(value: str) -> str:
    """A Lua string literal (our paths and names hold no quotes, but never trust that)."""
    return '"' + value.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'


def write_certificates(folder: Path, domain: str) -> tuple[Path, Path, Path]:
    """Write a CA and a server certificate for ``domain`` signed by it into ``folder``.

    Returns ``(ca_file, cert_file, key_file)`` (PEM). The CA's key is not kept:
    nothing else is ever signed with it. Both are valid for 30 days.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    now = dt.datetime.now(dt.timezone.utc) - dt.timedelta(minutes=5)  # tolerate small clock skew
    until = now + dt.timedelta(days=30)
    ca_key, key = ec.generate_private_key(ec.SECP256R1()), ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, f"marlax test CA for {domain}")])
    ca = (
        x509.CertificateBuilder()
        .subject_name(ca_name)
        .issuer_name(ca_name)
        .public_key(ca_key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False), critical=True
        )
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key()), critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    try:
        alt: x509.GeneralName = x509.IPAddress(ipaddress.ip_address(domain))
    except ValueError:
        alt = x509.DNSName(domain)
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, domain)]))
        .issuer_name(ca_name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(until)
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName([alt]), critical=False)
        .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH]), critical=False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()), critical=False
        )
        .sign(ca_key, hashes.SHA256())
    )
    ca_file, cert_file, key_file = folder / "ca.pem", folder / f"{domain}.crt", folder / f"{domain}.key"
    ca_file.write_bytes(ca.public_bytes(serialization.Encoding.PEM))
    cert_file.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    fd = os.open(key_file, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as handle:
        handle.write(
            key.private_bytes(
                serialization.Encoding.PEM,
                serialization.PrivateFormat.TraditionalOpenSSL,
                serialization.NoEncryption(),
            )
        )
    return ca_file, cert_file, key_file


class ProsodyServer:
    """A private Prosody on 127.0.0.1 for ``domain``, in a temporary folder (see the module docstring).

    ``accounts`` maps user names (the part before ``@``) to passwords, created
    before the server starts; ``allow_registration`` lets clients create their
    own accounts in-band as well (off by default: then only the listed
    accounts can log in). ``port`` ``None`` takes a free one.
    """

    def __init__(
        self,
        domain: str = "localhost",
        *,
        accounts: Mapping[str, str] | None = None,
        allow_registration: bool = False,
        port: int | None = None,
        folder: Path | str | None = None,
        start_timeout_s: float = 15.0,
        stop_timeout_s: float = 5.0,
    ):
        self.prosody, self.prosodyctl = find_prosody()
        self.domain, self.host = domain, LOOPBACK
        self.accounts = dict(accounts or {})
        self.allow_registration = allow_registration
        self.port = port if port is not None else free_tcp_port()
        self.start_timeout_s, self.stop_timeout_s = start_timeout_s, stop_timeout_s
        self._own_folder = folder is None
        self.folder = Path(tempfile.mkdtemp(prefix="marlax-prosody-")) if folder is None else Path(folder)
        self.config_file = self.folder / "prosody.cfg.lua"
        self.log_file = self.folder / "prosody.log"
        self.proc: subprocess.Popen | None = None
        self.ca_file: Path | None = None

    @classmethod
    def for_fleet(cls, fleet: Fleet, **options: object) -> ProsodyServer:
        """A server on the fleet's domain and port with the fleet's accounts (see :func:`fleet_accounts`)."""
        return cls(fleet.xmpp.domain, accounts=fleet_accounts(fleet), port=fleet.xmpp.port, **options)

    @property
    def address(self) -> XmppAddress:
        """Where agents connect, with the CA file of this server's certificate."""
        return XmppAddress(self.host, self.port, self.domain, self.ca_file)

    def _write_config(self) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        (self.folder / "data").mkdir(exist_ok=True)
        self.ca_file, cert, key = write_certificates(self.folder, self.domain)
        modules = ["roster", "saslauth", "tls", "disco", "ping"]
        if self.allow_registration:
            modules.append("register")
        lines = [
            "-- Generated by marlax.deploy.xmpp: a private server on loopback for one run.",
            f"data_path = {_lua(str(self.folder / 'data'))}",
            f"pidfile = {_lua(str(self.folder / 'prosody.pid'))}",
            f"certificates = {_lua(str(self.folder))}",
            f'log = {{ {{ levels = {{ min = "info" }}, to = "file", filename = {_lua(str(self.log_file))} }} }}',  # noqa: E501
            f"interfaces = {{ {_lua(LOOPBACK)} }}",
            f"c2s_interfaces = {{ {_lua(LOOPBACK)} }}",
            f"c2s_ports = {{ {self.port} }}",
            "c2s_direct_tls_ports = { }",
            "legacy_ssl_ports = { }",
            "s2s_ports = { }",
            "http_ports = { }",
            "https_ports = { }",
            "modules_enabled = { " + ", ".join(_lua(m) for m in modules) + " }",
            'modules_disabled = { "s2s", "s2s_auth_certs" }',
            f"allow_registration = {'true' if self.allow_registration else 'false'}",
            "min_seconds_between_registrations = 0",
            'authentication = "internal_hashed"',
            'storage = "internal"',
            "c2s_require_encryption = true",
            # Small stanzas must not wait for the peer's delayed ACK (Nagle's algorithm: ~40 ms each).
            "network_settings = { nagle = false, opportunistic_writes = true }",
            f'ssl = {{ key = {_lua(str(key))}, certificate = {_lua(str(cert))}, protocol = "tlsv1_2+" }}',
        ]
        if os.geteuid() == 0:
            lines.append("run_as_root = true  -- started as root (containers); nothing to switch to")
        lines += [f"VirtualHost {_lua(self.domain)}", ""]
        self.config_file.write_text("\n".join(lines))

    def register(self, user: str, password: str) -> None:
        """Create (or reset the password of) the account ``user@domain`` with ``prosodyctl``."""
        done = subprocess.run(
            [self.prosodyctl, "--config", str(self.config_file), "register", user, self.domain, password],
            capture_output=True,
            text=True,
            timeout=30,
        )
        if done.returncode != 0:
            raise MarlaxError(
                f"xmpp: prosodyctl could not register {user}@{self.domain}: {done.stdout.strip()}"
            )
        self.accounts[user] = password

    def start(self) -> ProsodyServer:
        """Write the config and certificates, create the accounts, start ``prosody``, wait for the port."""
        if self.proc is not None:
            return self
        self._write_config()
        for user, password in list(self.accounts.items()):
            self.register(user, password)
        self._spawn()
        return self

    def _spawn(self) -> None:
        log = open(self.folder / "prosody.stdout", "ab")  # noqa: SIM115 (the child keeps it)
        self.proc = subprocess.Popen(
            [self.prosody, "--config", str(self.config_file), "-F"],
            stdout=log,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            start_new_session=True,  # a Ctrl-C for the caller is not also one for the server
        )
        log.close()
        deadline = time.monotonic() + self.start_timeout_s
        while time.monotonic() < deadline:
            if self.proc.poll() is not None:
                break
            if wait_accepts(self.host, self.port, 0.1):
                return
        tail = self._log_tail()
        self.stop()
        raise MarlaxError(
            f"xmpp: prosody did not accept connections on {self.host}:{self.port} within "
            f"{self.start_timeout_s:g} s: {tail}"
        )

    def _log_tail(self) -> str:
        texts = []
        for name in ("prosody.stdout", "prosody.log"):
            path = self.folder / name
            if path.exists():
                texts += path.read_text(errors="replace").strip().splitlines()[-3:]
        return " | ".join(texts) or "no log"

    def stop(self) -> None:
        """End ``prosody`` (SIGTERM, then SIGKILL after ``stop_timeout_s``) and reap it."""
        proc, self.proc = self.proc, None
        if proc is None:
            return
        if proc.poll() is None:
            proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(self.stop_timeout_s)

    def restart(self, down_s: float = 0.0) -> None:
        """Stop the server, stay down ``down_s`` seconds, start it again on the same port and data."""
        self.stop()
        time.sleep(down_s)
        self._spawn()

    def close(self) -> None:
        """Stop the server and remove its temporary folder (when this object made it)."""
        self.stop()
        if self._own_folder:
            shutil.rmtree(self.folder, ignore_errors=True)

    def __enter__(self) -> ProsodyServer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.close()
