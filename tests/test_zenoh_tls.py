"""Zenoh over TLS with mutual authentication, as docs/links.md tells a user to turn it on for a
real winch (``stack.zenoh_protocol=tls``, certificates in ``stack.zenoh_config_file``): two peers
with certificates from one CA exchange records; a peer that trusts the CA but has no certificate
of its own, and a plain-TCP peer, cannot deliver anything."""

from __future__ import annotations

import json
import shutil
import subprocess
import time
from pathlib import Path

import pytest
import zenoh

from links.winch import DriveState
from tools.stack.ports import ports_for
from tools.stack.testing import free_instance
from tools.stack.zenoh_link import Inbox, Outbox, key, session_config

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs openssl")


def make_certificates(folder: Path) -> None:
    """A CA and one peer certificate for 127.0.0.1 (server and client use), EC P-256."""

    def openssl(*args: str) -> None:
        subprocess.run(["openssl", *args], cwd=folder, check=True, capture_output=True)

    ec = ("-newkey", "ec", "-pkeyopt", "ec_paramgen_curve:P-256", "-nodes")
    openssl("req", "-x509", *ec, "-keyout", "ca.key", "-out", "ca.pem", "-days", "1",
            "-subj", "/CN=awe-test-ca")  # fmt: skip
    openssl("req", *ec, "-keyout", "peer.key", "-out", "peer.csr", "-subj", "/CN=winch")
    (folder / "ext.cnf").write_text(
        "subjectAltName=IP:127.0.0.1\nextendedKeyUsage=serverAuth,clientAuth\n"
        "basicConstraints=CA:FALSE\n"
    )
    openssl("x509", "-req", "-in", "peer.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
            "-CAcreateserial", "-out", "peer.pem", "-days", "1", "-extfile", "ext.cnf")  # fmt: skip


def tls_file(folder: Path) -> Path:
    tls = {
        "root_ca_certificate": str(folder / "ca.pem"),
        "listen_certificate": str(folder / "peer.pem"),
        "listen_private_key": str(folder / "peer.key"),
        "connect_certificate": str(folder / "peer.pem"),
        "connect_private_key": str(folder / "peer.key"),
        "enable_mtls": True,
        "verify_name_on_connect": True,
    }
    path = folder / "zenoh.json5"
    path.write_text(json.dumps({"transport": {"link": {"tls": tls}}}))
    return path


def stranger(endpoint: str, root_ca: Path | None) -> zenoh.Session:
    cfg = zenoh.Config()
    cfg.insert_json5("mode", json.dumps("peer"))
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", "[]")
    cfg.insert_json5("connect/endpoints", json.dumps([endpoint]))
    if root_ca is not None:
        cfg.insert_json5("transport/link/tls/root_ca_certificate", json.dumps(str(root_ca)))
    return zenoh.open(cfg)


def test_mutual_tls_lets_the_stack_s_peers_in_and_nobody_else(tmp_path: Path):
    make_certificates(tmp_path)
    config = str(tls_file(tmp_path))
    port = ports_for(free_instance()).zenoh
    prefix = "awe/tls-test"
    with (
        zenoh.open(session_config("127.0.0.1", port, True, "tls", config)) as hub,
        zenoh.open(session_config("127.0.0.1", port, False, "tls", config)) as peer,
    ):
        inbox = Inbox(hub, prefix, DriveState)
        out = Outbox(peer, prefix, DriveState)
        out.wait_subscribed(10.0)
        out.put(DriveState(8000, 1.0, 2.0, 300.0))
        assert inbox.next(5.0) == DriveState(8000, 1.0, 2.0, 300.0)
        for endpoint, root_ca in ((f"tls/127.0.0.1:{port}", tmp_path / "ca.pem"),
                                  (f"tcp/127.0.0.1:{port}", None)):  # fmt: skip
            with stranger(endpoint, root_ca) as intruder:
                pub = intruder.declare_publisher(key(prefix, DriveState))
                time.sleep(1.0)  # the certified peer matched within 0.03 s here
                assert not pub.matching_status.matching, endpoint
                pub.put(DriveState(16000, 9.0, 9.0, 9.0).pack())
        time.sleep(0.3)
        assert inbox.latest() is None  # nothing from the strangers
