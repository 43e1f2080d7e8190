"""zenoh's mutual TLS and access control for a run: who may connect, and what each process may send.

Every session of a run presents a certificate signed by the run's own CA, with its role as the
common name (ground_station, onboard, sim_bridge, router), and checks its peer's the same way, so
a session without such a certificate cannot connect at all. On top of that, one access-control
list, the same in every session, says what each common name may send; each node enforces it on
what arrives over its links (zenoh's ACL matches the remote end of a link by its certificate's
common name). Only the ground station may query (setpoint uploads, commands) or put where it
likes; the onboard and the sim bridge may publish and declare queryables only under their own key
prefixes, and any process may subscribe and declare only its own liveliness token. A name the
list does not know gets nothing, either way. A router forwards what its own list let in, so a
child trusts the router as it trusts the ground station (docs/design.md, "Security").
"""

from __future__ import annotations

import argparse
import base64
import datetime as dt
import ipaddress
import os
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from ..errors import UserError
from .topics import ALIVE, ROOT

ROLES = ("ground_station", "onboard", "sim_bridge", "router")
CA_FILE = "ca.pem"
VALID_DAYS = 30  # longer than any run: zenoh refuses to reconnect with an expired certificate
CLOCK_SKEW_S = 300  # certificates are valid from this long before their making (hosts' clocks differ)
#: what each role may send, as (messages, key expressions); every role may also subscribe, query liveliness,
#: reply to a query it was allowed to see, and declare its own liveliness token
OWN_PREFIX = {"onboard": f"{ROOT}/onboard/**", "sim_bridge": f"{ROOT}/sim/**"}
READING = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "reply"]
PUBLISHING = ["put", "delete", "declare_queryable"]
EVERYTHING = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
              "liveliness_query", "declare_liveliness_subscriber"]


def role_file(directory: Path, role: str) -> Path:
    """The PEM file (certificate, then private key) of one role."""
    return directory / f"{role}.pem"


def create_pki(directory: Path, hosts: tuple[str, ...] = ("127.0.0.1", "localhost"),
               roles: tuple[str, ...] = ROLES) -> Path:
    """A new CA and a certificate per role in `directory` (0700; files 0600), valid for these host names or
    addresses (tests add a role the access list does not know). The CA's private key is never written: nobody can
    mint another certificate for this run."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o700)
    now = dt.datetime.now(dt.timezone.utc)
    begin, end = now - dt.timedelta(seconds=CLOCK_SKEW_S), now + dt.timedelta(days=VALID_DAYS)
    ca_key = ec.generate_private_key(ec.SECP256R1())
    ca_name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "cable_lift run CA")])
    ca = (x509.CertificateBuilder().subject_name(ca_name).issuer_name(ca_name).public_key(ca_key.public_key())
          .serial_number(x509.random_serial_number()).not_valid_before(begin).not_valid_after(end)
          .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
          .add_extension(x509.KeyUsage(digital_signature=True, key_cert_sign=True, crl_sign=True,
                                       content_commitment=False, key_encipherment=False, data_encipherment=False,
                                       key_agreement=False, encipher_only=False, decipher_only=False),
                         critical=True)
          .sign(ca_key, hashes.SHA256()))
    names = [x509.IPAddress(ipaddress.ip_address(h)) if _is_address(h) else x509.DNSName(h) for h in hosts]
    _write_private(directory / CA_FILE, ca.public_bytes(serialization.Encoding.PEM))
    for role in roles:
        key = ec.generate_private_key(ec.SECP256R1())
        cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, role)]))
                .issuer_name(ca_name).public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(begin).not_valid_after(end)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .add_extension(x509.ExtendedKeyUsage([ExtendedKeyUsageOID.SERVER_AUTH,
                                                      ExtendedKeyUsageOID.CLIENT_AUTH]), critical=False)
                .add_extension(x509.SubjectAlternativeName(names), critical=False)  # TLS checks these, not the CN
                .sign(ca_key, hashes.SHA256()))
        _write_private(role_file(directory, role), cert.public_bytes(serialization.Encoding.PEM) + key.private_bytes(
            serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8, serialization.NoEncryption()))
    return directory


def _is_address(host: str) -> bool:
    try:
        ipaddress.ip_address(host)
    except ValueError:
        return False
    return True


def _write_private(path: Path, data: bytes) -> None:
    """Write a file readable by its owner only, from its creation on."""
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(data)


@dataclass(frozen=True)
class TlsIdentity:
    """One session's certificate, key and the run's CA (PEM text), handed to zenoh inline: no file is kept open."""

    role: str
    ca_pem: str
    cert_pem: str
    key_pem: str

    @classmethod
    def load(cls, directory: Path, role: str) -> "TlsIdentity":
        """The role's identity from a directory that create_pki wrote (UserError naming the file otherwise)."""
        paths = (directory / CA_FILE, role_file(directory, role))
        try:
            ca, mine = (p.read_text(encoding="ascii") for p in paths)
        except (OSError, UnicodeDecodeError) as exc:
            raise UserError(f"--zenoh-tls {directory}: cannot read {exc.filename or paths[0]} ({exc}); give the "
                            "directory `fly` made in the run directory (zenoh_tls) or `ground-station pki DIR` "
                            "wrote") from None
        cut = mine.find("-----BEGIN PRIVATE KEY-----")
        if "-----BEGIN CERTIFICATE-----" not in ca or cut <= 0:
            raise UserError(f"--zenoh-tls {directory}: {paths[1]} must hold a certificate and then its private key "
                            "(PEM); make the directory again with `ground-station pki DIR`")
        return cls(role, ca, mine[:cut], mine[cut:])

    def tls_config(self) -> dict[str, Any]:
        """transport.link.tls: mutual TLS, names checked, certificates inline (base64 of the PEM text)."""
        def b64(pem: str) -> str:
            return base64.b64encode(pem.encode("ascii")).decode("ascii")

        cert, key = b64(self.cert_pem), b64(self.key_pem)
        return {"root_ca_certificate_base64": b64(self.ca_pem), "enable_mtls": True, "verify_name_on_connect": True,
                "listen_certificate_base64": cert, "listen_private_key_base64": key,
                "connect_certificate_base64": cert, "connect_private_key_base64": key}


def _grants(role: str) -> list[tuple[list[str], list[str]]]:
    """What a remote with this certificate name may send (ingress)."""
    if role in ("ground_station", "router"):  # the router forwards only what its own list let in
        return [(EVERYTHING, ["**"])]
    return [(READING, ["**"]), (["liveliness_token"], [f"{ALIVE}/{role}"]), (PUBLISHING, [OWN_PREFIX[role]])]


def access_control() -> dict[str, Any]:
    """The run's access-control list (the same in every session): by default nothing passes; each known name may
    send what _grants says, and receives anything."""
    rules, policies = [], []
    for role in ROLES:
        ids = []
        for i, (messages, keys) in enumerate(_grants(role)):
            ids.append(f"{role}_in_{i}")
            rules.append({"id": ids[-1], "permission": "allow", "flows": ["ingress"], "messages": messages,
                          "key_exprs": keys})
        ids.append(f"{role}_out")
        rules.append({"id": ids[-1], "permission": "allow", "flows": ["egress"], "messages": EVERYTHING,
                      "key_exprs": ["**"]})
        policies.append({"id": f"{role}_policy", "rules": ids, "subjects": [role]})
    subjects = [{"id": role, "cert_common_names": [role]} for role in ROLES]
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def add_zenoh_security_arguments(p: argparse.ArgumentParser, *, required: bool = True, router: bool = True) -> None:
    """--zenoh-tls DIR | --no-zenoh-tls (`required`: one of them), and --zenoh-router ENDPOINT (`router`), worded
    the same in every process."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--zenoh-tls", metavar="DIR", type=Path, help="zenoh over mutual TLS with the certificates "
                       "in DIR (`fly` makes zenoh_tls in its run directory; `ground-station pki DIR` makes one for "
                       "several hosts)" + ("" if required else "; default: a new set for the run"))
    group.add_argument("--no-zenoh-tls", action="store_true", help="zenoh over plain TCP without access control, "
                       "for zenoh tools without the certificates: anyone who reaches the endpoints can then upload "
                       "setpoints and command the onboard")
    if router:
        p.add_argument("--zenoh-router", metavar="ENDPOINT", help="join the run through this zenoh router (every "
                       "process its client; `ground-station router` runs one) instead of the ground station's "
                       "listeners")


def identity_from(args: argparse.Namespace, role: str, prog: str) -> TlsIdentity | None:
    """The role's TLS identity the arguments name (None with --no-zenoh-tls, after a warning on stderr)."""
    if args.no_zenoh_tls:
        print(f"{prog}: warning: zenoh TLS and access control are off (--no-zenoh-tls): anyone who reaches the "
              "zenoh endpoints can upload setpoints and command the onboard", file=sys.stderr, flush=True)
        return None
    if args.zenoh_tls is None:
        raise UserError(f"{prog}: zenoh TLS is on by default: give --zenoh-tls DIR (the zenoh_tls directory that "
                        "`fly` makes in its run directory, or one that `ground-station pki DIR` made), or "
                        "--no-zenoh-tls")
    return TlsIdentity.load(args.zenoh_tls, role)
