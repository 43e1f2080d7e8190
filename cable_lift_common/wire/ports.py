"""Every UDP and TCP port of a SITL run, from one base (PX4's multi-vehicle SITL layout at base 14540).

PX4 instance k talks to its offboard API on 14540 + k from local port 14580 + k and to a GCS on
14550 from 18570 + k. Here the same offsets hang off `base`, so one number moves a whole run and
parallel runs or tests never meet. The payload tracker (the motion-capture source of the payload's
pose) sits at slot 9, which caps the SITL at 9 vehicles.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from typing import TYPE_CHECKING

from ..errors import UserError
from ..flag_types import int_range

if TYPE_CHECKING:
    from ..mission import Mission

DEFAULT_BASE = 14540
MAX_VEHICLES = 9
PAYLOAD_SLOT = 9  # the payload tracker uses the ports a tenth vehicle would
GCS_OFFSET = 10  # 14550
ZENOH_OFFSET = 20  # 14560: the ground station's zenoh link listener (setpoints, commands); its log listener is next
LOCAL_OFFBOARD_OFFSET = 40  # 14580 + k
LOCAL_GCS_OFFSET = 4030  # 18570 + k
HIGHEST_OFFSET = LOCAL_GCS_OFFSET + PAYLOAD_SLOT


@dataclass(frozen=True)
class PortMap:
    """The ports of one run with `vehicles` vehicles (all on one host unless the endpoints say otherwise)."""

    base: int = DEFAULT_BASE

    def __post_init__(self) -> None:
        if not 1024 <= self.base <= 65535 - HIGHEST_OFFSET:
            raise ValueError(f"port base {self.base} must lie in [1024, {65535 - HIGHEST_OFFSET}]")

    def offboard(self, k: int) -> int:
        """Where the onboard process listens for vehicle k (k = 0..8) and the payload tracker (k = 9)."""
        return self.base + k

    def vehicle_offboard_local(self, k: int) -> int:
        """The sim bridge's socket that vehicle k (or the tracker, k = 9) uses toward the onboard process."""
        return self.base + LOCAL_OFFBOARD_OFFSET + k

    def vehicle_gcs_local(self, k: int) -> int:
        """The sim bridge's socket that vehicle k (or the tracker) uses toward the GCS."""
        return self.base + LOCAL_GCS_OFFSET + k

    @property
    def gcs(self) -> int:
        """Where a ground control station listens (QGroundControl's 14550 at the default base)."""
        return self.base + GCS_OFFSET

    @property
    def zenoh(self) -> int:
        """The ground station's zenoh listening port (default endpoint tcp/127.0.0.1:<this>)."""
        return self.base + ZENOH_OFFSET

    def all_ports(self, vehicles: int) -> list[int]:
        """Every port a run with this many vehicles binds (for tests that look for a free base)."""
        slots = [*range(vehicles), PAYLOAD_SLOT]
        return sorted({self.gcs, self.zenoh, self.zenoh + 1, *(self.offboard(k) for k in slots),
                       *(self.vehicle_offboard_local(k) for k in slots), *(self.vehicle_gcs_local(k) for k in slots)})


def default_zenoh_endpoint(ports: PortMap, host: str = "127.0.0.1", protocol: str = "tls") -> str:
    """The ground station's zenoh link endpoint when none is given."""
    return f"{protocol}/{host}:{ports.zenoh}"


def log_endpoint(link: str) -> str:
    """The ground station's log listener: its link endpoint's next port (tcp/host:P -> tcp/host:P+1)."""
    head, _, port = link.rpartition(":")
    if not head or not port.isdigit() or not 0 < int(port) < 65535:
        raise UserError(f"zenoh endpoint {link!r} has no port to put the log listener next to; give one as "
                        "proto/host:port, e.g. tcp/127.0.0.1:14560")
    return f"{head}:{int(port) + 1}"


def ground_station_endpoints(link: str) -> list[str]:
    """What the sim bridge and the onboard connect to: the ground station's link and log sessions (the link one
    may go and come back, docs/design.md "Faults"; the log one records on)."""
    return [link, log_endpoint(link)]


def run_ports(mission: "Mission", port_base: int | None, zenoh_endpoint: str | None,
              tls: bool = True) -> tuple[PortMap, str]:
    """A process's ports and zenoh endpoint: its options first, then the mission's [runtime], then the defaults
    (tls/ or tcp/ as zenoh TLS is on or off)."""
    if mission.system.n > MAX_VEHICLES:
        raise UserError(f"mission {mission.name} has {mission.system.n} UAVs; the SITL port layout takes at most "
                        f"{MAX_VEHICLES}")
    rt = mission.spec.runtime
    try:
        ports = PortMap(port_base if port_base is not None else rt.port_base)
    except ValueError as exc:
        raise UserError(f"--port-base: {exc}") from None
    return ports, zenoh_endpoint or rt.zenoh_endpoint or default_zenoh_endpoint(ports,
                                                                                protocol="tls" if tls else "tcp")


def add_port_arguments(p: argparse.ArgumentParser, zenoh_help: str = "the ground station's zenoh endpoint to "
                       "connect to") -> None:
    """--port-base N and --zenoh ENDPOINT, worded the same in every process."""
    p.add_argument("--port-base", type=int_range(1024, 65535 - HIGHEST_OFFSET, hint=f"e.g. {DEFAULT_BASE}"),
                   metavar="N", help="base of every port (default: the mission's "
                   f"[runtime] port_base, {DEFAULT_BASE})")
    p.add_argument("--zenoh", metavar="ENDPOINT", help=f"{zenoh_help} (default tls/127.0.0.1:<port base + "
                   f"{ZENOH_OFFSET}>, tcp/ with --no-zenoh-tls)")
