"""Make the CA and the identity certificates of a keys directory (``salamander keys``).

Uses the ``cryptography`` package (the ``keys`` extra), imported here only: the services read the
files through zenoh and never need it. Keys are EC P-256 in PKCS#8 PEM, unencrypted (zenoh cannot
load encrypted keys), written with mode 0600. Every certificate carries SANs for localhost,
127.0.0.1 and the hosts given, because zenoh checks the server's SANs (not its CN) on connect.
"""

from __future__ import annotations

import datetime
import ipaddress
import os
from pathlib import Path
from typing import Any

from wire.security import CA_CERT, CA_KEY, SecurityError, common_name, role_of

CA_NAME = "salamander-ca"
DEFAULT_DAYS = 365
DEFAULT_HOSTS = ("localhost", "127.0.0.1")


def _crypto() -> Any:
    try:
        import cryptography  # noqa: F401
    except ImportError as exc:
        raise SecurityError(
            "`salamander keys` needs the cryptography package: pip install 'salamander-stack[keys]'"
        ) from exc
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    return x509, hashes, serialization, ec, ExtendedKeyUsageOID, NameOID


def _write_private(path: Path, data: bytes) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, 0o600)


def _key_pem(key: Any) -> bytes:
    _x509, _h, serialization, *_ = _crypto()
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _now() -> datetime.datetime:
    return datetime.datetime.now(datetime.UTC)


def init_ca(directory: Path, days: int = DEFAULT_DAYS * 10) -> None:
    """Create ``directory`` with a new CA (``ca.key`` 0600, ``ca.crt``)."""
    x509, hashes, serialization, ec, _eku, NameOID = _crypto()
    directory.mkdir(parents=True, exist_ok=True)
    os.chmod(directory, 0o700)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, CA_NAME)])
    now = _now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(False, False, False, False, False, True, True, False, False),
            critical=True,
        )
        .sign(key, hashes.SHA256())
    )
    _write_private(directory / CA_KEY, _key_pem(key))
    (directory / CA_CERT).write_bytes(cert.public_bytes(serialization.Encoding.PEM))


def add_identity(
    directory: Path, name: str, hosts: tuple[str, ...] = (), days: int = DEFAULT_DAYS
) -> tuple[Path, Path]:
    """Sign a new key pair for ``name`` with the CA in ``directory``; (cert, key) paths.

    Replaces an existing identity of that name (a rotation: restart the processes that use it).
    """
    x509, hashes, serialization, ec, ExtendedKeyUsageOID, NameOID = _crypto()
    role_of(name)
    ca_key_path, ca_cert_path = directory / CA_KEY, directory / CA_CERT
    if not ca_key_path.is_file() or not ca_cert_path.is_file():
        raise SecurityError(
            f"{directory}: no CA ({CA_KEY}, {CA_CERT}); run `salamander keys init {directory}` "
            "first, or add identities on the machine that holds the CA key"
        )
    ca_key = serialization.load_pem_private_key(ca_key_path.read_bytes(), password=None)
    ca_cert = x509.load_pem_x509_certificate(ca_cert_path.read_bytes())
    key = ec.generate_private_key(ec.SECP256R1())
    sans: list[Any] = []
    for host in (*DEFAULT_HOSTS, *hosts):
        try:
            sans.append(x509.IPAddress(ipaddress.ip_address(host)))
        except ValueError:
            sans.append(x509.DNSName(host))
    now = _now()
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
        .issuer_name(ca_cert.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=days))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(x509.SubjectAlternativeName(sans), critical=False)
        .add_extension(
            # Every identity may listen (robot, router) and connect (all of them).
            x509.ExtendedKeyUsage(
                [ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
        .sign(ca_key, hashes.SHA256())
    )
    cert_path, key_path = directory / f"{name}.crt", directory / f"{name}.key"
    _write_private(key_path, _key_pem(key))
    cert_path.write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    return cert_path, key_path


def fleet_names(robot_ids: list[str]) -> list[str]:
    """The identities ``keys init`` makes: robot and planner per robot, operator, observer,
    router."""
    names = []
    for rid in robot_ids:
        names += [common_name("robot", rid), common_name("planner", rid)]
    return [*names, "operator", "observer", "router"]


def init_keys(
    directory: Path,
    robot_ids: list[str],
    hosts: tuple[str, ...] = (),
    force: bool = False,
    days: int = DEFAULT_DAYS,
) -> list[str]:
    """A new CA and every identity of ``fleet_names(robot_ids)`` in ``directory``; the names.

    An existing, non-empty ``directory`` is refused unless ``force`` (then its files are replaced).
    """
    names = fleet_names(robot_ids)
    if directory.exists() and any(directory.iterdir()) and not force:
        raise SecurityError(
            f"{directory} already exists and is not empty: keys are never overwritten; choose "
            "another directory or pass --force to replace every key in it"
        )
    if force and directory.exists():
        # A replaced CA invalidates every old certificate: none may stay in the roster.
        for old in [*directory.glob("*.crt"), *directory.glob("*.key")]:
            old.unlink()
    init_ca(directory)
    for name in names:
        add_identity(directory, name, hosts, days)
    return names
