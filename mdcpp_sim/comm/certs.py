"""Making a run's certificate authority and certificates (``mdcpp certs``).

One run CA signs one certificate for the kernel (``CN=kernel``) and one per robot
(``CN=robot-<id>``); zenoh's mutual TLS checks every peer against the CA, and the kernel's
access control (:mod:`mdcpp_sim.comm.security`) tells robots apart by these common names. Each
certificate names the hosts given (subjectAltName; default ``localhost`` and ``127.0.0.1``):
the hosts the kernel is dialled by. Only the kernel's certificate may serve (extended key usage
server and client auth); a robot's may only dial (client auth), so a robot that takes the
kernel's address cannot pose as the kernel to another robot.

The CA's private key is used once and never written: nobody, not even its maker, can sign
another certificate of this CA, so a stolen directory cannot mint a new robot. A new team (or
another robot) needs a new directory. Private keys are written with mode 0600, before anything
else is written every target is checked, and nothing is overwritten without ``force``.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import ipaddress
import os
import re
import secrets
import shutil
import tempfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from mdcpp_sim.comm.security import CA_FILE, KERNEL, identity_files, robot_identity
from mdcpp_sim.errors import InputError

DEFAULT_DAYS = 365
_HOSTNAME = re.compile(r"(?=.{1,253}$)([A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)"
                       r"(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*\.?")


@dataclass(frozen=True)
class CertSet:
    """What :func:`make_certs` wrote: the CA certificate and each identity's (cert, key)."""

    ca: Path
    identities: dict[str, tuple[Path, Path]]


def parse_hosts(text: str) -> list[x509.GeneralName]:
    """``--hosts``: comma-separated DNS names and IP addresses, as subjectAltName entries."""
    names: list[x509.GeneralName] = []
    for item in (h.strip() for h in text.split(",")):
        if not item:
            raise InputError(f"--hosts {text!r}: an empty host name")
        try:
            names.append(x509.IPAddress(ipaddress.ip_address(item)))
        except ValueError:
            if not _HOSTNAME.fullmatch(item):
                raise InputError(f"--hosts {text!r}: {item!r} is neither an IP address nor a "
                                 f"host name") from None
            names.append(x509.DNSName(item))
    return names


def make_certs(directory: Path, robot_ids: Sequence[int], hosts: Sequence[x509.GeneralName],
               *, days: int = DEFAULT_DAYS, force: bool = False) -> CertSet:
    """Write a fresh run CA's certificate and the kernel's and each robot's certificate and key
    into ``directory`` (created, mode 0700, if missing). Raises :class:`InputError` if a file
    is there already (unless ``force``) or the directory cannot be written; nothing is written
    then."""
    names = [KERNEL] + [robot_identity(r) for r in robot_ids]
    files = {name: identity_files(directory, name) for name in names}
    targets = [directory / CA_FILE] + [p for pair in files.values() for p in pair]
    if directory.exists() and not directory.is_dir():
        raise InputError(f"{directory}: not a folder")
    try:
        directory.mkdir(mode=0o700, parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"{directory}: cannot create the certificate folder: "
                         f"{e.strerror or e}") from None
    if not os.access(directory, os.W_OK | os.X_OK):
        raise InputError(f"{directory}: cannot write into this folder (permission denied)")
    there = [p for p in targets if p.exists() or p.is_symlink()]
    if there and not force:
        raise InputError(f"{directory}: already holds {', '.join(p.name for p in there)}; "
                         f"use another folder, or --force to replace them (every certificate "
                         f"of the old CA stops working)")

    now = _dt.datetime.now(_dt.timezone.utc)
    not_before, not_after = now - _dt.timedelta(hours=1), now + _dt.timedelta(days=days)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME,
                                            f"mdcpp run CA {secrets.token_hex(4)}")])
    ca_ski = x509.SubjectKeyIdentifier.from_public_key(ca_key.public_key())
    ca_cert = (
        x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name)
        .public_key(ca_key.public_key()).serial_number(x509.random_serial_number())
        .not_valid_before(not_before).not_valid_after(not_after)
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False,
                                     key_encipherment=False, data_encipherment=False,
                                     key_agreement=False, key_cert_sign=True, crl_sign=True,
                                     encipher_only=False, decipher_only=False), critical=True)
        .add_extension(ca_ski, critical=False)
        .sign(ca_key, hashes.SHA256())
    )
    _write(directory / CA_FILE, ca_cert.public_bytes(serialization.Encoding.PEM), 0o644)
    for name, (cert_path, key_path) in files.items():
        key = ec.generate_private_key(ec.SECP256R1())
        # Only the kernel's certificate may serve (TLS server auth, for the hosts it is dialled
        # by); a robot's only dials out, so a robot cannot pose as the kernel to another robot.
        usages = ([ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH]
                  if name == KERNEL else [ExtendedKeyUsageOID.CLIENT_AUTH])
        builder = (
            x509.CertificateBuilder()
            .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
            .issuer_name(ca_name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(not_before).not_valid_after(not_after)
            .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False,
                                         key_encipherment=False, data_encipherment=False,
                                         key_agreement=False, key_cert_sign=False,
                                         crl_sign=False, encipher_only=False,
                                         decipher_only=False), critical=True)
            .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
            .add_extension(x509.SubjectAlternativeName(list(hosts)), critical=False)
            .add_extension(x509.AuthorityKeyIdentifier.from_issuer_subject_key_identifier(
                ca_ski), critical=False)
        )
        cert = builder.sign(ca_key, hashes.SHA256())
        _write(key_path, key.private_bytes(serialization.Encoding.PEM,
                                           serialization.PrivateFormat.PKCS8,
                                           serialization.NoEncryption()), 0o600)
        _write(cert_path, cert.public_bytes(serialization.Encoding.PEM), 0o644)
    return CertSet(ca=directory / CA_FILE, identities=files)


@contextlib.contextmanager
def throwaway_certs(robot_ids: Sequence[int], hosts: Sequence[str] = ("localhost", "127.0.0.1")
                    ) -> Iterator[Path]:
    """A fresh CA and certificates for one run, in a private temporary folder removed
    afterwards (``--agents spawn`` without ``--tls``): the kernel and the agents it starts
    talk over mutual TLS with access control, and nothing is left to steal once the run ends
    (the CA's key is never written, as with :func:`make_certs`)."""
    folder = Path(tempfile.mkdtemp(prefix="mdcpp-certs-"))  # mode 0700
    try:
        make_certs(folder, robot_ids, parse_hosts(",".join(hosts)), days=2)
        yield folder
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def _write(path: Path, data: bytes, mode: int) -> None:
    """Write ``data`` to a file of mode ``mode`` (a replaced file gets that mode too, and a
    symlink in its place is replaced, never followed)."""
    if path.is_symlink() or path.exists():
        path.unlink()
    try:
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    except OSError as e:
        raise InputError(f"{path}: cannot write: {e.strerror or e}") from None
    with os.fdopen(fd, "wb") as f:
        os.fchmod(f.fileno(), mode)  # whatever the umask
        f.write(data)
