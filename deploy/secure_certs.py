"""A secured fleet's certificates: its own certificate authority and one certificate per part.

The router and every part hold a certificate signed by the fleet's CA. The common name of a
part's certificate is its user name (``world``, ``car-1``, ...). Over mutual TLS
(``transport.link.tls.enable_mtls``) the router admits only sessions whose certificate the CA
signed, and the traffic is encrypted. The router's certificate names the loopback address and
``localhost``, which a part checks as it connects (``verify_name_on_connect``). Keys are ECDSA
P-256; certificates are valid for `VALID_DAYS`.
"""

from __future__ import annotations

import datetime
import ipaddress
from collections.abc import Sequence
from typing import NamedTuple

from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

VALID_DAYS = 825
"""How long a fleet's certificates are valid [days] (the longest most TLS stacks accept)."""
ROUTER_HOSTS = ("127.0.0.1", "::1", "localhost")
"""The names the router's certificate holds by default: loopback only."""


class Issued(NamedTuple):
    """A certificate and its private key, both PEM."""

    certificate_pem: bytes
    key_pem: bytes


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def _name(common_name: str, fleet: str) -> x509.Name:
    return x509.Name(
        [
            x509.NameAttribute(NameOID.ORGANIZATION_NAME, f"tidemark fleet {fleet}"),
            x509.NameAttribute(NameOID.COMMON_NAME, common_name),
        ]
    )


def make_authority(fleet: str, now: datetime.datetime) -> Issued:
    """A new CA for `fleet`, valid from `now`."""
    key = ec.generate_private_key(ec.SECP256R1())
    name = _name(f"tidemark {fleet} CA", fleet)
    certificate = (
        x509.CertificateBuilder()
        .subject_name(name)
        .issuer_name(name)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
        .add_extension(
            x509.KeyUsage(
                digital_signature=True,
                key_cert_sign=True,
                crl_sign=True,
                content_commitment=False,
                key_encipherment=False,
                data_encipherment=False,
                key_agreement=False,
                encipher_only=False,
                decipher_only=False,
            ),
            critical=True,
        )
        .sign(key, hashes.SHA256())
    )
    return Issued(certificate.public_bytes(serialization.Encoding.PEM), _key_pem(key))


def issue(
    authority: Issued,
    fleet: str,
    user: str,
    now: datetime.datetime,
    hosts: Sequence[str] = (),
) -> Issued:
    """A certificate for part `user` (its common name) signed by `authority`, for both ends of
    a TLS link; `hosts` (addresses or names) go into its subject alternative names, which a
    router's certificate needs."""
    ca_certificate = x509.load_pem_x509_certificate(authority.certificate_pem)
    ca_key = serialization.load_pem_private_key(authority.key_pem, password=None)
    key = ec.generate_private_key(ec.SECP256R1())
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(user, fleet))
        .issuer_name(ca_certificate.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now - datetime.timedelta(minutes=5))
        .not_valid_after(now + datetime.timedelta(days=VALID_DAYS))
        .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
        .add_extension(
            x509.ExtendedKeyUsage(
                [x509.oid.ExtendedKeyUsageOID.SERVER_AUTH, x509.oid.ExtendedKeyUsageOID.CLIENT_AUTH]
            ),
            critical=False,
        )
    )
    if hosts:
        builder = builder.add_extension(
            x509.SubjectAlternativeName([_alt_name(h) for h in hosts]), critical=False
        )
    certificate = builder.sign(ca_key, hashes.SHA256())
    return Issued(certificate.public_bytes(serialization.Encoding.PEM), _key_pem(key))


def check_host(host: str) -> str:
    """`host` if it is an IP address or a DNS name; ValueError naming it otherwise."""
    try:
        ipaddress.ip_address(host)
        return host
    except ValueError:
        pass
    labels = host.split(".")
    if host and all(
        0 < len(label) <= 63 and label.isascii() and label.replace("-", "").isalnum()
        for label in labels
    ):
        return host
    raise ValueError(
        f"--router-host {host!r}: expected an IP address or a host name (no port, no protocol)"
    )


def _alt_name(host: str) -> x509.GeneralName:
    try:
        return x509.IPAddress(ipaddress.ip_address(host))
    except ValueError:
        return x509.DNSName(host)


def common_name(certificate_pem: bytes) -> str:
    """The common name a certificate was issued to."""
    certificate = x509.load_pem_x509_certificate(certificate_pem)
    (attribute,) = certificate.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(attribute.value)


def subject_names(certificate_pem: bytes) -> list[str]:
    """The addresses and host names a certificate is valid for (its subject alternative names)."""
    certificate = x509.load_pem_x509_certificate(certificate_pem)
    try:
        names = certificate.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    ips = [str(ip) for ip in names.get_values_for_type(x509.IPAddress)]
    return ips + list(names.get_values_for_type(x509.DNSName))
