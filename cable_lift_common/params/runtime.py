"""[runtime] section: the SITL's ports and endpoints, link rates, PX4-style timeouts, lockstep and streaming."""

from __future__ import annotations

from dataclasses import dataclass

from ..schema import in_range, param, positive
from ..wire.ports import DEFAULT_BASE, HIGHEST_OFFSET


@dataclass(frozen=True)
class RuntimeParams:
    """How the three processes meet (ports from one base) and the timeouts of the vehicles and the lockstep."""

    port_base: int = param(DEFAULT_BASE, doc="every UDP/TCP port of a run is an offset from this "
                           "(cable_lift_common/wire/ports.py; PX4's multi-vehicle SITL layout at 14540)",
                           check=in_range(1024, 65535 - HIGHEST_OFFSET), hint="e.g. 14540, or 24540 for a second run")
    zenoh_endpoint: str | None = param(None, doc="the ground station's zenoh link listener; its log listener "
                                       "takes the next port (default tls/127.0.0.1:<port_base + 20>, tcp/ with "
                                       "--no-zenoh-tls)", hint='e.g. "tls/127.0.0.1:14560"')
    telemetry_rate_hz: float | None = param(None, doc="rate of ATTITUDE_QUATERNION and LOCAL_POSITION_NED on "
                                            "the offboard link, Hz (default: the controller rate; ODOMETRY, which "
                                            "the onboard flies on, always streams at the controller rate); must "
                                            "divide the controller rate", check=positive, hint="e.g. 100")
    gcs_rate_hz: float = param(10.0, doc="telemetry rate on each vehicle's GCS link, Hz (the offboard link runs "
                               "at the controller rate); must divide the controller rate", check=positive,
                               hint="e.g. 10")
    offboard_loss_timeout_s: float = param(0.5, doc="a vehicle in OFFBOARD without a setpoint for this long "
                                           "(simulated time) enters its failsafe, like PX4's COM_OF_LOSS_T",
                                           check=in_range(0.05, 10.0), hint="e.g. 0.5")
    hover_stream_s: float = param(1.0, doc="the onboard streams the hover setpoint this long before arming "
                                  "(PX4 wants a setpoint stream before OFFBOARD)", check=in_range(0.5, 60.0),
                                  hint="e.g. 1")
    link_timeout_s: float = param(1.0, doc="wall time without any packet from a vehicle before its link counts "
                                  "as lost", check=in_range(0.1, 60.0), hint="e.g. 1")
    lockstep_resend_s: float = param(0.25, doc="wall time the bridge waits for a tick's commands before resending "
                                     "its telemetry", check=in_range(0.01, 10.0), hint="e.g. 0.25")
    lockstep_resends: int = param(8, doc="resends of one tick before the bridge gives up with an error",
                                  check=in_range(1, 1000), hint="e.g. 8")
    startup_timeout_s: float = param(60.0, doc="wall time the bridge waits for the first commands (process "
                                     "start, compiled-code loading)", check=in_range(1.0, 600.0), hint="e.g. 60")
    setpoint_lead_s: float = param(5.0, doc="the ground station keeps the onboard's setpoint buffer this far "
                                   "ahead of the mission clock, s", check=in_range(0.1, 600.0), hint="e.g. 5")
    setpoint_chunk_s: float = param(1.0, doc="mission time per setpoint chunk, s", check=in_range(0.01, 60.0),
                                    hint="e.g. 1")
    telemetry_loss_s: float = param(0.2, doc="simulated time a vehicle's ODOMETRY may be missing before the onboard "
                                    "stops trusting its held estimate and enters the failsafe (shorter gaps are "
                                    "ridden through on the held estimate)", check=in_range(0.02, 10.0),
                                    hint="e.g. 0.2")
    failsafe_hold_s: float = param(2.0, doc="after a failsafe the payload holds this long (simulated time), then "
                                   "descends once every vehicle flies OFFBOARD", check=in_range(0.0, 600.0),
                                   hint="e.g. 2")
    ground_loss_s: float = param(20.0, doc="simulated time the ground station may stay lost (its zenoh session "
                                 "gone) before the onboard enters its failsafe, like PX4's data-link loss "
                                 "(COM_DL_LOSS_T); until then it flies the buffered stream and waits at its end",
                                 check=in_range(0.5, 600.0), hint="e.g. 20")
