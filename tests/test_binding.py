"""Every link of the stack binds to loopback unless ``stack.host`` says otherwise (issue 8,
security): the defaults, the Zenoh session configuration of each process, and each MAVLink
endpoint the processes open. The running stack's sockets are checked in test_fuzz_zenoh."""

from __future__ import annotations

import json
from pathlib import Path

from awe_core.params import load_params
from tools.closed_loop import ClosedLoop
from tools.stack.component import ComponentContext
from tools.stack.firmware_process import GroundLink
from tools.stack.gcs_link import GroundToolLink
from tools.stack.mavlink_udp import MavlinkUdp
from tools.stack.testing import free_instance
from tools.stack.zenoh_link import session_config

LOOPBACK = "127.0.0.1"


def zenoh_endpoints(host: str, is_hub: bool) -> list[str]:
    cfg = session_config(host, 7447, is_hub)
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False  # no discovery
    return json.loads(cfg.get_json("listen/endpoints")) + json.loads(
        cfg.get_json("connect/endpoints")
    )


def test_every_default_endpoint_is_loopback(tmp_path: Path):
    params = load_params()
    assert params.stack.host == LOOPBACK
    for is_hub in (True, False):
        for endpoint in zenoh_endpoints(params.stack.host, is_hub):
            assert endpoint.startswith(f"tcp/{LOOPBACK}:"), endpoint
    assert MavlinkUdp(1, 1).sock.getsockname()[0] == LOOPBACK  # the HIL client's
    ctx = ComponentContext.make("firmware", params, free_instance(), tmp_path, False, 1.0)
    loop = ClosedLoop(params)
    loop.tick()
    ground = GroundLink(ctx, loop.flight)  # the supervisor link's server
    tools = GroundToolLink(loop.flight, ctx.host, (ctx.ports.gcs, ctx.ports.api), 1, 1,
                           tmp_path / "ground.tlog")  # fmt: skip
    try:
        assert ground.udp.sock.getsockname() == (LOOPBACK, ctx.ports.ground)
        for ep in tools.endpoints:
            assert ep.sock.getsockname()[0] == LOOPBACK
            assert ep.peer[0] == LOOPBACK
    finally:
        ground.udp.close()
        tools.close()


def test_another_interface_only_by_explicit_option():
    params = load_params(overrides=["stack.host=192.0.2.7"])
    for endpoint in zenoh_endpoints(params.stack.host, True):
        assert endpoint == "tcp/192.0.2.7:7447"
