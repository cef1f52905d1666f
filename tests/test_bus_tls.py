"""TLS settings from the [bus] table take effect: a session that trusts the test CA connects over tls/ and receives;
one that trusts another CA gets no link. Certificates are made here with the openssl command."""

from __future__ import annotations

import shutil
import subprocess
import time
from pathlib import Path

from bus_peer import free_endpoint
from touchstack.apps import bus

if shutil.which("openssl") is None:  # run.sh installs it; a missing tool must fail here, not skip the TLS test
    raise RuntimeError("tests/test_bus_tls.py needs the openssl command (apt-get install openssl)")


def make_ca(d: Path, name: str) -> tuple[Path, Path]:
    key, pem = d / f"{name}.key", d / f"{name}.pem"
    subprocess.run(["openssl", "req", "-x509", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(pem),
                    "-days", "2", "-subj", f"/CN={name}"], check=True, capture_output=True)
    return key, pem


def make_server_cert(d: Path, ca_key: Path, ca_pem: Path) -> tuple[Path, Path]:
    key, csr, pem, ext = d / "srv.key", d / "srv.csr", d / "srv.pem", d / "ext.cnf"
    ext.write_text("subjectAltName=DNS:localhost,IP:127.0.0.1\nbasicConstraints=CA:FALSE\n"
                   "extendedKeyUsage=serverAuth\n")
    subprocess.run(["openssl", "req", "-newkey", "rsa:2048", "-nodes", "-keyout", str(key), "-out", str(csr),
                    "-subj", "/CN=localhost"], check=True, capture_output=True)
    subprocess.run(["openssl", "x509", "-req", "-in", str(csr), "-CA", str(ca_pem), "-CAkey", str(ca_key),
                    "-CAcreateserial", "-out", str(pem), "-days", "2", "-extfile", str(ext)], check=True,
                   capture_output=True)
    return key, pem


def test_tls_endpoint_with_and_without_the_right_ca(tmp_path: Path) -> None:
    ca_key, ca_pem = make_ca(tmp_path, "touchstack-test-ca")
    _, other_ca = make_ca(tmp_path, "someone-else")
    srv_key, srv_pem = make_server_cert(tmp_path, ca_key, ca_pem)
    ep = "tls/localhost:" + free_endpoint().rsplit(":", 1)[1]
    server = bus.open_session(bus.parse_bus_config({
        "listen": [ep], "multicast_scouting": False, "tls_listen_certificate": str(srv_pem),
        "tls_listen_private_key": str(srv_key)}))
    got: list[bytes] = []
    sub = server.declare_subscriber("touchstack/**", lambda s: got.append(s.payload.to_bytes()))
    try:
        stranger = bus.open_session(bus.parse_bus_config({
            "connect": [ep], "multicast_scouting": False, "tls_root_ca_certificate": str(other_ca)}))
        try:
            time.sleep(1.0)
            assert stranger.info.peers_zid() == []  # the server's certificate is not signed by a CA it trusts
        finally:
            stranger.close()
        client = bus.open_session(bus.parse_bus_config({
            "connect": [ep], "multicast_scouting": False, "tls_root_ca_certificate": str(ca_pem)}))
        try:
            end = time.monotonic() + 20
            while not got and time.monotonic() < end:
                client.put("touchstack/lab/probe/ping", b"over tls")
                time.sleep(0.05)
            assert got and got[0] == b"over tls"
            assert all(str(link.dst).startswith("tls/") for link in client.info.links())
        finally:
            client.close()
    finally:
        sub.undeclare()
        server.close()
