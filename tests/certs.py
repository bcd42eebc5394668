"""Certificates for tests and benches of TLS rigs: a certificate authority made for one test, the Zenoh
settings for mutual TLS, and access control that lets only the rig's certificates touch ``hil/**``."""

from __future__ import annotations

import datetime
import ipaddress
from pathlib import Path


class RigCA:
    """A certificate authority made for one test, and certificates it signs (files in ``folder``)."""

    def __init__(self, folder: Path):
        from cryptography import x509
        from cryptography.hazmat.primitives import hashes
        from cryptography.hazmat.primitives.asymmetric import ec
        from cryptography.x509.oid import NameOID

        self._x509, self._hashes, self._ec, self._oid = x509, hashes, ec, NameOID
        self.folder = folder
        self._key = ec.generate_private_key(ec.SECP256R1())
        self._name = x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, "hil test CA")])
        now = datetime.datetime.now(datetime.timezone.utc)
        self._cert = (x509.CertificateBuilder().subject_name(self._name).issuer_name(self._name)
                      .public_key(self._key.public_key()).serial_number(x509.random_serial_number())
                      .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(days=1))
                      .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
                      .sign(self._key, hashes.SHA256()))
        self.ca = self._write("ca.pem", self._pem(self._cert))

    @staticmethod
    def _pem(cert) -> bytes:
        from cryptography.hazmat.primitives import serialization

        return cert.public_bytes(serialization.Encoding.PEM)

    def _write(self, name: str, data: bytes) -> str:
        path = self.folder / name
        path.write_bytes(data)
        return str(path)

    def issue(self, cn: str, ips: list[str]) -> tuple[str, str]:
        """(certificate, key) files for ``cn``, valid for these addresses."""
        from cryptography.hazmat.primitives import serialization

        x509 = self._x509
        key = self._ec.generate_private_key(self._ec.SECP256R1())
        now = datetime.datetime.now(datetime.timezone.utc)
        sans = [x509.DNSName(cn)] + [x509.IPAddress(ipaddress.ip_address(ip)) for ip in ips]
        cert = (x509.CertificateBuilder().subject_name(x509.Name([x509.NameAttribute(self._oid.COMMON_NAME, cn)]))
                .issuer_name(self._name).public_key(key.public_key()).serial_number(x509.random_serial_number())
                .not_valid_before(now - datetime.timedelta(minutes=5)).not_valid_after(now + datetime.timedelta(days=1))
                .add_extension(x509.SubjectAlternativeName(sans), critical=False)
                .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
                .sign(self._key, self._hashes.SHA256()))
        pem_key = key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                                    serialization.NoEncryption())
        return self._write(f"{cn}.pem", self._pem(cert)), self._write(f"{cn}.key", pem_key)

    def mtls(self, cn: str, ips: list[str]) -> dict[str, object]:
        """Zenoh settings for mutual TLS with one certificate for listening and connecting."""
        cert, key = self.issue(cn, ips)
        tls = "transport/link/tls/"
        return {tls + "root_ca_certificate": self.ca, tls + "listen_certificate": cert, tls + "listen_private_key": key,
                tls + "connect_certificate": cert, tls + "connect_private_key": key, tls + "enable_mtls": True}


ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token",
                "liveliness_query", "declare_liveliness_subscriber"]


def rig_acl(*common_names: str) -> dict[str, object]:
    """Access control: only sessions with these certificate names may touch ``hil/**``; the rest is denied."""
    return {"access_control": {
        "enabled": True, "default_permission": "deny",
        "rules": [{"id": "hil", "messages": ALL_MESSAGES, "flows": ["ingress", "egress"], "permission": "allow",
                   # `**` never matches a chunk that starts with `@`: hil's own traffic is named explicitly
                   "key_exprs": ["hil/**", "hil/*/@ack/*", "hil/*/@ctl", "hil/*/@status/*", "hil/*/@alive/*"]}],
        "subjects": [{"id": "rig", "cert_common_names": list(common_names)}],
        "policies": [{"rules": ["hil"], "subjects": ["rig"]}],
    }}
