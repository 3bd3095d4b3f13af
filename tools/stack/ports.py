"""Network ports of one stack instance, so several stacks (or test runs) can share a machine.

Instance ``n`` uses every default port plus ``n``: instance 0 is the default stack, tests pick a
free instance with :func:`find_free_instance`.
"""

from __future__ import annotations

import socket
from dataclasses import dataclass, fields

MAX_INSTANCE = 99


@dataclass(frozen=True)
class Ports:
    """The ports of one stack instance (all on 127.0.0.1 unless configured otherwise).

    hil: simulator <-> firmware link (sensor and actuator messages).
    ground: firmware <-> supervisor link.
    zenoh: the Zenoh hub.
    gcs, api: where the vehicle sends its telemetry for ground stations (QGroundControl listens on
    14550) and for API clients (MAVSDK listens on 14540), as PX4's SITL does. Like PX4's, these
    two ranges overlap for instances 10 and up (API of instance n + 10 = GCS of instance n):
    :func:`find_free_instance` skips an instance whose overlapping neighbour runs.
    """

    hil: int
    ground: int
    zenoh: int
    gcs: int
    api: int


DEFAULT_PORTS = Ports(hil=4560, ground=14580, zenoh=7447, gcs=14550, api=14540)


def _check_instance(instance: int) -> None:
    if isinstance(instance, bool) or not isinstance(instance, int):
        raise ValueError(f"stack instance must be an integer 0..{MAX_INSTANCE}, got {instance!r}")
    if not 0 <= instance <= MAX_INSTANCE:
        raise ValueError(f"stack instance must be 0..{MAX_INSTANCE}, got {instance}")


def ports_for(instance: int, base: Ports = DEFAULT_PORTS) -> Ports:
    """The ports of stack ``instance`` (0..99): every port of ``base`` plus ``instance``."""
    _check_instance(instance)
    return Ports(**{f.name: getattr(base, f.name) + instance for f in fields(Ports)})


def _port_free(port: int, host: str = "127.0.0.1") -> bool:
    """Whether ``port`` can be bound on ``host`` for both UDP and TCP right now."""
    for kind in (socket.SOCK_DGRAM, socket.SOCK_STREAM):
        with socket.socket(socket.AF_INET, kind) as sock:
            try:
                sock.bind((host, port))
            except OSError:
                return False
    return True


def _running(instance: int, base: Ports) -> bool:
    """Whether a stack seems to run as ``instance``: one of the ports its components bind (HIL,
    ground link, Zenoh hub) is taken. The ground-tool ports are where tools listen, so they tell
    nothing about the vehicle that sends to them."""
    ports = ports_for(instance, base)
    return not all(_port_free(p) for p in (ports.hil, ports.ground, ports.zenoh))


def find_free_instance(start: int = 10, base: Ports = DEFAULT_PORTS, step: int = 1) -> int:
    """The first instance from ``start`` up to 99 whose ports are all free (UDP and TCP) and
    whose ground-tool ports no running stack sends to: instance n + k, k = gcs - api (10 by
    default), sends its API telemetry to n's GCS port, and n - k its GCS telemetry to n's API port.

    The ports are probed by binding and closing, so another process may still take them before the
    caller does; good enough for tests, which use instances 10 and up by default. ``step``: try
    only every step-th instance from ``start``.
    """
    _check_instance(start)
    shift = base.gcs - base.api
    for instance in range(start, MAX_INSTANCE + 1, step):
        ports = ports_for(instance, base)
        if not all(_port_free(getattr(ports, f.name)) for f in fields(Ports)):
            continue
        overlapping = [i for i in (instance - shift, instance + shift) if 0 <= i <= MAX_INSTANCE]
        if shift != 0 and any(_running(i, base) for i in overlapping):
            continue
        return instance
    raise RuntimeError(f"no stack instance in {start}..{MAX_INSTANCE} has all its ports free")
