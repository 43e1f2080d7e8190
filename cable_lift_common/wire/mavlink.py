"""The one module that imports pymavlink: ids, PX4 modes, UDP links, and the ENU <-> NED/FRD messages.

MAVLink 2, common dialect (CRC through fastcrc). Every conversion between the project's ENU/FLU
and MAVLink's NED/FRD goes through `cable_lift_common.frames`, the one place. Positions of every
vehicle and of the payload are in one shared frame: the mission's world frame, as NED.

System ids: vehicle k is k + 1 (component 1, the autopilot); the payload tracker (the motion
capture that measures the payload) is TRACKER_SYSTEM; the onboard computer ONBOARD_SYSTEM with
component 191; a GCS uses 255. A link sends what one tick queued in as few datagrams as fit
MAX_DATAGRAM (MAVLink parsers read a byte stream, and PX4's UDP transport also packs several frames
per datagram), and splits what it receives back into frames.
"""

from __future__ import annotations

import itertools
import math
import os
import socket
import struct
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any

os.environ["MAVLINK20"] = "1"  # before pymavlink is imported anywhere in the process

import numpy as np  # noqa: E402
from pymavlink.dialects.v20 import common as mavlink2  # noqa: E402
from pymavlink.generator import mavcrc  # noqa: E402

from ..frames import flu_to_frd, rot_of_wire_quat  # noqa: E402
from ..so3 import Array  # noqa: E402
from .mavlink_signing import SIGNED_FLAG, Signer, Verifier  # noqa: E402

MALFORMED = "malformed"  # a frame refused because it does not decode (length, CRC, unknown message)
FOREIGN = "foreign_sender"  # a frame refused because its sender is not the one peer of the link

VEHICLE_COMPONENT = mavlink2.MAV_COMP_ID_AUTOPILOT1
ONBOARD_SYSTEM, ONBOARD_COMPONENT = 200, mavlink2.MAV_COMP_ID_ONBOARD_COMPUTER
TRACKER_SYSTEM, TRACKER_COMPONENT = 201, mavlink2.MAV_COMP_ID_VISUAL_INERTIAL_ODOMETRY
STATUSTEXT_MAX = 50  # characters in one STATUSTEXT

MSG_ID = {name: getattr(mavlink2, f"MAVLINK_MSG_ID_{name}") for name in (
    "HEARTBEAT", "SYS_STATUS", "ATTITUDE_QUATERNION", "LOCAL_POSITION_NED", "ODOMETRY", "STATUSTEXT",
    "COMMAND_LONG", "COMMAND_ACK", "SET_ATTITUDE_TARGET")}

# PX4's custom mode: main mode in bits 16..23, sub mode in bits 24..31 (px4_custom_mode.h)
PX4_MAIN_AUTO, PX4_MAIN_OFFBOARD = 4, 6
PX4_SUB_AUTO_LOITER, PX4_SUB_AUTO_LAND = 3, 6
MODE_HOLD = (PX4_MAIN_AUTO, PX4_SUB_AUTO_LOITER)
MODE_OFFBOARD = (PX4_MAIN_OFFBOARD, 0)
MODE_NAMES = {MODE_HOLD: "HOLD", MODE_OFFBOARD: "OFFBOARD", (PX4_MAIN_AUTO, PX4_SUB_AUTO_LAND): "LAND"}

# SET_ATTITUDE_TARGET type_mask bits
IGNORE_BODY_RATES = 0b111
IGNORE_THRUST = mavlink2.ATTITUDE_TARGET_TYPEMASK_THROTTLE_IGNORE
IGNORE_ATTITUDE = mavlink2.ATTITUDE_TARGET_TYPEMASK_ATTITUDE_IGNORE
MAX_BODY_RATES = tuple(math.radians(d) for d in (220.0, 220.0, 200.0))  # rad/s: PX4's MC_{ROLL,PITCH,YAW}RATE_MAX


def vehicle_system_id(k: int) -> int:
    """MAVLink system id of vehicle k (0-based)."""
    return k + 1


def px4_custom_mode(mode: tuple[int, int]) -> int:
    """HEARTBEAT custom_mode of a PX4 (main, sub) mode."""
    main, sub = mode
    return (main << 16) | (sub << 24)


def px4_mode_of(custom_mode: int) -> tuple[int, int]:
    """(main, sub) from a HEARTBEAT custom_mode."""
    return (custom_mode >> 16) & 0xFF, (custom_mode >> 24) & 0xFF


def mode_name(custom_mode: int) -> str:
    """A PX4 mode's name as a GCS shows it (unknown modes by number)."""
    mode = px4_mode_of(custom_mode)
    return MODE_NAMES.get(mode, f"MODE_{mode[0]}.{mode[1]}")


def frame_message_id(frame: bytes) -> int | None:
    """Message id from a MAVLink 2 frame's header without parsing it (None for anything else)."""
    if len(frame) < 12 or frame[0] != 0xFD:
        return None
    return frame[7] | (frame[8] << 8) | (frame[9] << 16)


def frame_sender(frame: bytes) -> tuple[int, int] | None:
    """(system id, component id) from a MAVLink 2 frame's header, or None."""
    if len(frame) < 12 or frame[0] != 0xFD:
        return None
    return frame[5], frame[6]


def frame_sequence(frame: bytes) -> int | None:
    """The sender's packet sequence number (0..255) from a MAVLink 2 header, or None."""
    return frame[4] if len(frame) >= 12 and frame[0] == 0xFD else None


MAX_DATAGRAM = 1472  # bytes: an Ethernet MTU less the IPv4 and UDP headers, so no datagram is fragmented


def split_frames(datagram: bytes) -> list[bytes]:
    """The MAVLink 2 frames of one datagram, in order, by their headers' lengths; bytes that do not start a
    MAVLink 2 header end the walk and are returned as one last piece, which no decoder accepts (counted bad)."""
    frames = []
    start, size = 0, len(datagram)
    while start < size:
        if datagram[start] != 0xFD or size - start < 12:
            frames.append(datagram[start:])
            break
        end = start + 12 + datagram[start + 1] + (
            mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN if datagram[start + 2] & SIGNED_FLAG else 0)
        frames.append(datagram[start:end])
        start = end
    return frames


def parser() -> mavlink2.MAVLink:
    """A MAVLink 2 parser (one per peer: it tracks sequence numbers and partial frames)."""
    return mavlink2.MAVLink(None, srcSystem=0, srcComponent=0)


def decode_frame(frame: bytes) -> mavlink2.MAVLink_message | None:
    """One frame decoded by pymavlink's own parser (None when it does not decode): the reference for tests."""
    try:
        msgs = parser().parse_buffer(frame) or []
    except mavlink2.MAVError:
        return None
    msgs = [m for m in msgs if m.get_type() != "BAD_DATA"]
    return msgs[0] if msgs else None


@dataclass(frozen=True)
class PayloadLayout:
    """How one message's payload unpacks: its struct, CRC extra, and each field's slice of the unpacked tuple."""

    name: str
    crc_extra: int
    unpacker: struct.Struct
    slices: tuple[tuple[str, int, int, bool], ...]  # (field, first item, end or -1 for a scalar, is text), wire order


@cache
def _payload_layout(msg_id: int) -> PayloadLayout | None:
    """The payload layout of a message id of the common dialect (None for an id it does not define)."""
    cls = mavlink2.mavlink_map.get(msg_id)
    if cls is None:
        return None
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    lengths = dict(zip(cls.ordered_fieldnames, cls.array_lengths))
    starts = itertools.accumulate(cls.lengths, initial=0)  # unpacked items per field, wire order (char array: 1)
    slices = tuple((name, start, start + items if kinds[name] != "char" and lengths[name] > 0 else -1,
                    kinds[name] == "char")
                   for name, start, items in zip(cls.ordered_fieldnames, starts, cls.lengths))
    return PayloadLayout(cls.msgname, cls.crc_extra, cls.unpacker, slices)


def _crc_ok(frame: bytes, end: int, crc_extra: int) -> bool:
    """The frame's X.25 checksum over header and payload plus the message's CRC extra (MAVLink 2)."""
    return _crc16(frame[1:end] + bytes((crc_extra,))) == frame[end] | (frame[end + 1] << 8)


def _checked_layout(frame: bytes) -> PayloadLayout | None:
    """The layout of a MAVLink 2 frame of a known message whose length and CRC check out, or None.

    Like a parser without a key, it does not check signatures.
    """
    msg_id = frame_message_id(frame)
    layout = None if msg_id is None else _payload_layout(msg_id)
    if layout is None:
        return None
    end = 10 + frame[1]
    signature = mavlink2.MAVLINK_SIGNATURE_BLOCK_LEN if frame[2] & SIGNED_FLAG else 0
    if len(frame) != end + 2 + signature or not _crc_ok(frame, end, layout.crc_extra):
        return None
    return layout


def decode_fields(frame: bytes) -> tuple[str, dict[str, Any]] | None:
    """(message name, fields) of a MAVLink 2 frame, CRC checked, or None: the fields `decode_frame` gives.

    About six times cheaper than pymavlink's parser (the hot paths decode every frame with it).
    """
    layout = _checked_layout(frame)
    if layout is None:
        return None
    size = layout.unpacker.size  # MAVLink 2 drops trailing zero bytes of the payload: put them back
    values = layout.unpacker.unpack(frame[10:10 + frame[1]].ljust(size, b"\x00")[:size])
    return layout.name, {name: _text(values[i]) if text else (values[i] if stop < 0 else list(values[i:stop]))
                         for name, i, stop, text in layout.slices}


@cache
def _pack_layout(name: str) -> tuple[int, int, struct.Struct, tuple[tuple[str, bool], ...]]:
    """(message id, CRC extra, payload struct, (field, is array) in wire order) of a message without text fields."""
    cls = getattr(mavlink2, f"MAVLink_{name.lower()}_message")
    kinds = dict(zip(cls.fieldnames, cls.fieldtypes))
    if "char" in kinds.values():
        raise ValueError(f"{name} has text fields: pack it with pymavlink")
    return cls.id, cls.crc_extra, cls.unpacker, tuple((f, n > 0) for f, n in zip(cls.ordered_fieldnames,
                                                                                  cls.array_lengths))


@cache
def _packs_fast(name: str) -> bool:
    """`pack_fields` handles this message (it has no text fields)."""
    try:
        _pack_layout(name)
    except ValueError:
        return False
    return True


def _crc16(data: bytes) -> int:
    """MAVLink's CRC-16/MCRF4XX (fastcrc when installed, as pymavlink uses it)."""
    return mavcrc.mcrf4xx(data, 0xFFFF) if mavcrc.mcrf4xx is not None else mavlink2.x25crc(data).crc


def pack_fields(mav: mavlink2.MAVLink, name: str, fields: dict[str, Any], signer: Signer | None = None) -> bytes:
    """The MAVLink 2 frame pymavlink's `<name>_encode(...).pack(mav)` gives, without building message objects.

    Same layout (pymavlink's own struct and CRC extra), same trailing-zero truncation, same checksum:
    the bytes are identical (tests compare them), at a fraction of the cost on the per-tick path. With a
    signer, the frame is signed as pymavlink signs it (incompatibility flag, then the signature block).
    """
    msg_id, crc_extra, layout, order = _pack_layout(name)
    values: list[Any] = []
    for key, array in order:
        if array:
            values.extend(fields[key])
        else:
            values.append(fields[key])
    payload = layout.pack(*values).rstrip(b"\x00") or b"\x00"
    header = struct.pack("<BBBBBBBHB", 253, len(payload), SIGNED_FLAG if signer else 0, 0, mav.seq, mav.srcSystem,
                         mav.srcComponent, msg_id & 0xFFFF, msg_id >> 16)
    body = header + payload
    frame = body + struct.pack("<H", _crc16(body[1:] + bytes((crc_extra,))))
    return frame if signer is None else signer.sign(frame)


def _text(value: bytes) -> str:
    """A char array as text, cut at the first NUL (as pymavlink decodes them)."""
    return value.split(b"\x00", 1)[0].decode("ascii", "replace")


@dataclass
class LinkCounters:
    """Messages sent, received and lost (sequence gaps) on one link end."""

    sent: int = 0
    received: int = 0
    lost: int = 0
    refused: dict[str, int] = field(default_factory=dict)  # frames not acted on, per reason (signing, MALFORMED,
    # FOREIGN)
    _last_seq: int | None = None

    def count_received(self, frame: bytes) -> None:
        """Count a received frame and the gap its sequence number reveals."""
        self.received += 1
        seq = frame_sequence(frame)
        if seq is None:
            return
        if self._last_seq is not None:
            self.lost += (seq - self._last_seq - 1) % 256
        self._last_seq = seq


class UdpLink:
    """One MAVLink endpoint: a UDP socket on 127.0.0.1:local (or host) talking to a fixed or learned peer.

    `remote` None: frames go to the first peer heard from (nothing is sent before).
    """

    def __init__(self, system: int, component: int, local: tuple[str, int],
                 remote: tuple[str, int] | None = None, *, key: bytes | None = None, link_id: int = 0) -> None:
        """key: MAVLink 2 signing (mavlink_signing): frames out are signed with it and `refusal` checks frames in
        against it; link_id tells this link's signed streams apart."""
        self.mav = mavlink2.MAVLink(None, srcSystem=system, srcComponent=component)
        self.signer = Signer(key, link_id) if key is not None else None
        self.verifier = Verifier(key) if key is not None else None
        if self.signer is not None:  # pymavlink signs what it packs (text messages) with the same key and stamps
            self.mav.signing.secret_key, self.mav.signing.link_id = key, link_id
            self.mav.signing.sign_outgoing = True
        self.remote = remote
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 1 << 20)
        try:
            self.sock.bind(local)
        except OSError as exc:
            self.sock.close()
            raise OSError(f"cannot bind UDP {local[0]}:{local[1]} ({exc.strerror}); another run may use this "
                          "port base: choose another --port-base") from None
        self.sock.setblocking(False)
        self.counters = LinkCounters()
        self._queued: list[bytes] = []

    def fileno(self) -> int:
        """For select()."""
        return self.sock.fileno()

    def send(self, msg: Outgoing) -> bytes | None:
        """Pack and transmit now (with anything queued before); returns the frame, or None with no peer yet."""
        frame = self.queue(msg)
        return frame if self.flush() else None

    def pack(self, msg: Outgoing) -> bytes:
        """The frame of `msg` with this link's next sequence number (per-tick messages by `pack_fields`; text
        messages by pymavlink); signed when the link has a key."""
        name, fields = msg
        if _packs_fast(name):
            frame = pack_fields(self.mav, name, fields, self.signer)
        else:
            if self.signer is not None:
                self.mav.signing.timestamp = self.signer.next_timestamp()
            frame = getattr(self.mav, f"{name.lower()}_encode")(**fields).pack(self.mav)
        self.mav.seq = (self.mav.seq + 1) % 256  # as pymavlink's MAVLink.send does after packing
        return frame

    def queue(self, msg: Outgoing) -> bytes:
        """Pack `msg` now and hold it for the next `flush`; returns the frame."""
        frame = self.pack(msg)
        self._queued.append(frame)
        return frame

    def flush(self) -> list[bytes]:
        """Send the queued frames, as many per datagram as fit MAX_DATAGRAM: the peer reads a tick in one or a few
        system calls. Returns the frames that left (none with no peer yet: they are dropped)."""
        return self.transmit(self.take_queued())

    def take_queued(self) -> list[bytes]:
        """The queued frames, taken off the queue unsent (for a simulated radio to pass on with `transmit`)."""
        frames, self._queued = self._queued, []
        return frames

    def transmit(self, frames: list[bytes]) -> list[bytes]:
        """Send these packed frames now, as `flush` does; returns those that left."""
        if self.signer is not None and frames:
            self.signer.catch_up()  # the next datagram's stamps start from the wall clock
        if self.remote is None or not frames:
            return []
        datagram = b""
        for frame in frames:
            if datagram and len(datagram) + len(frame) > MAX_DATAGRAM:
                self._sendto(datagram)
                datagram = b""
            datagram += frame
        self._sendto(datagram)
        self.counters.sent += len(frames)
        return frames

    def _sendto(self, datagram: bytes) -> None:
        try:
            self.sock.sendto(datagram, self.remote)
        except (BlockingIOError, ConnectionRefusedError):
            pass  # like a radio: the frames left, nobody took them (counted as sent)

    def receive(self) -> list[bytes]:
        """Every frame of every datagram waiting now (non-blocking); learns the peer when none is fixed."""
        frames = []
        while True:
            try:
                data, addr = self.sock.recvfrom(65536)
            except (BlockingIOError, ConnectionRefusedError):
                return frames
            if self.remote is None:
                self.remote = addr
            for frame in split_frames(data):
                self.counters.count_received(frame)
                frames.append(frame)

    def refusal(self, frame: bytes) -> str | None:
        """Why a received frame must not be acted on (unsigned, bad signature, replayed), counted per reason; None
        when the link has no key or the frame is signed by it and new."""
        reason = None if self.verifier is None else self.verifier.refusal(frame)
        if reason is not None:
            self.count_refused(reason)
        return reason

    def decode(self, frame: bytes) -> tuple[str, dict[str, Any]] | None:
        """`decode_fields` of a received frame; one that does not decode is counted as refused (MALFORMED), so
        dropped garbage shows in the link's counters."""
        decoded = decode_fields(frame)
        if decoded is None:
            self.count_refused(MALFORMED)
        return decoded

    def count_refused(self, reason: str) -> None:
        """Count a received frame that is not acted on."""
        self.counters.refused[reason] = self.counters.refused.get(reason, 0) + 1

    def close(self) -> None:
        """Release the port."""
        self.sock.close()


# ------------------------------------------------------------------ telemetry (ENU state -> MAVLink)
Outgoing = tuple[str, dict[str, Any]]  # (MAVLink message name, its fields): what UdpLink.send packs


def heartbeat(*, vehicle: bool, armed: bool = False, mode: tuple[int, int] = MODE_HOLD,
              state: int = mavlink2.MAV_STATE_STANDBY) -> Outgoing:
    """HEARTBEAT of a PX4 quadrotor (vehicle) or of a non-autopilot component (tracker, onboard, GCS)."""
    if not vehicle:
        return "HEARTBEAT", dict(type=mavlink2.MAV_TYPE_ONBOARD_CONTROLLER, autopilot=mavlink2.MAV_AUTOPILOT_INVALID,
                                 base_mode=0, custom_mode=0, system_status=mavlink2.MAV_STATE_ACTIVE, mavlink_version=3)
    base = mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink2.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return "HEARTBEAT", dict(type=mavlink2.MAV_TYPE_QUADROTOR, autopilot=mavlink2.MAV_AUTOPILOT_PX4, base_mode=base,
                             custom_mode=px4_custom_mode(mode), system_status=state, mavlink_version=3)


_SENSORS = (mavlink2.MAV_SYS_STATUS_SENSOR_3D_GYRO | mavlink2.MAV_SYS_STATUS_SENSOR_3D_ACCEL
            | mavlink2.MAV_SYS_STATUS_SENSOR_ANGULAR_RATE_CONTROL
            | mavlink2.MAV_SYS_STATUS_SENSOR_ATTITUDE_STABILIZATION)


def sys_status() -> Outgoing:
    """SYS_STATUS: the simulated sensors are present and healthy; no battery model (voltage unknown)."""
    return "SYS_STATUS", dict(onboard_control_sensors_present=_SENSORS, onboard_control_sensors_enabled=_SENSORS,
                              onboard_control_sensors_health=_SENSORS, load=0, voltage_battery=65535,
                              current_battery=-1, battery_remaining=-1, drop_rate_comm=0, errors_comm=0,
                              errors_count1=0, errors_count2=0, errors_count3=0, errors_count4=0,
                              onboard_control_sensors_present_extended=0, onboard_control_sensors_enabled_extended=0,
                              onboard_control_sensors_health_extended=0)


TelemetryRow = list  # one body's WIRE_ROW floats (frames.wire_rows): p_ned, v_ned, v_frd, q_ned_frd, rates_frd


def attitude_quaternion(t_ms: int, row: TelemetryRow) -> Outgoing:
    """ATTITUDE_QUATERNION: NED/FRD quaternion (w, x, y, z) and FRD body rates."""
    return "ATTITUDE_QUATERNION", dict(time_boot_ms=t_ms, q1=row[9], q2=row[10], q3=row[11], q4=row[12],
                                       rollspeed=row[13], pitchspeed=row[14], yawspeed=row[15],
                                       repr_offset_q=(0.0, 0.0, 0.0, 0.0))


def local_position_ned(t_ms: int, row: TelemetryRow) -> Outgoing:
    """LOCAL_POSITION_NED in the mission's world frame as NED."""
    return "LOCAL_POSITION_NED", dict(time_boot_ms=t_ms, x=row[0], y=row[1], z=row[2], vx=row[3], vy=row[4],
                                      vz=row[5])


_UNKNOWN_COVARIANCE = (float("nan"),) + (0.0,) * 20  # MAVLink: NaN in the first element = unknown


def odometry(t_us: int, row: TelemetryRow, estimator: int) -> Outgoing:
    """ODOMETRY: pose in LOCAL_NED (the world frame), velocity and rates in BODY_FRD."""
    return "ODOMETRY", dict(time_usec=t_us, frame_id=mavlink2.MAV_FRAME_LOCAL_NED,
                            child_frame_id=mavlink2.MAV_FRAME_BODY_FRD, x=row[0], y=row[1], z=row[2], q=row[9:13],
                            vx=row[6], vy=row[7], vz=row[8], rollspeed=row[13], pitchspeed=row[14],
                            yawspeed=row[15], pose_covariance=_UNKNOWN_COVARIANCE,
                            velocity_covariance=_UNKNOWN_COVARIANCE, reset_counter=0, estimator_type=estimator,
                            quality=100)


ESTIMATOR_AUTOPILOT = mavlink2.MAV_ESTIMATOR_TYPE_AUTOPILOT
ESTIMATOR_MOCAP = mavlink2.MAV_ESTIMATOR_TYPE_MOCAP


def odometry_row(f: dict[str, Any]) -> tuple[int, list[float]]:
    """(time_usec, the ODOMETRY_ROW floats that frames.enu_from_odometry_rows converts) from decoded fields."""
    return int(f["time_usec"]), [f["x"], f["y"], f["z"], *f["q"], f["vx"], f["vy"], f["vz"], f["rollspeed"],
                                 f["pitchspeed"], f["yawspeed"]]


def statustext(severity: int, text: str) -> Outgoing:
    """STATUSTEXT, cut to the 50 characters one message holds."""
    return "STATUSTEXT", dict(severity=severity, text=text[:STATUSTEXT_MAX].encode("ascii", "replace"), id=0,
                              chunk_seq=0)


SEVERITY_INFO, SEVERITY_WARNING, SEVERITY_CRITICAL = (mavlink2.MAV_SEVERITY_INFO, mavlink2.MAV_SEVERITY_WARNING,
                                                      mavlink2.MAV_SEVERITY_CRITICAL)


# ------------------------------------------------------------------ commands
CMD_ARM_DISARM = mavlink2.MAV_CMD_COMPONENT_ARM_DISARM
CMD_DO_SET_MODE = mavlink2.MAV_CMD_DO_SET_MODE
RESULT_ACCEPTED, RESULT_DENIED, RESULT_UNSUPPORTED = (mavlink2.MAV_RESULT_ACCEPTED, mavlink2.MAV_RESULT_DENIED,
                                                      mavlink2.MAV_RESULT_UNSUPPORTED)


def command_long(target_system: int, command: int, *params: float) -> Outgoing:
    """COMMAND_LONG to a vehicle's autopilot (params 1..7, missing ones 0)."""
    p = [float(v) for v in params] + [0.0] * (7 - len(params))
    return "COMMAND_LONG", dict(target_system=target_system, target_component=VEHICLE_COMPONENT, command=command,
                                confirmation=0, **{f"param{i + 1}": p[i] for i in range(7)})


def arm_command(target_system: int, arm: bool) -> Outgoing:
    """COMMAND_LONG MAV_CMD_COMPONENT_ARM_DISARM (param1 1 = arm, 0 = disarm)."""
    return command_long(target_system, CMD_ARM_DISARM, 1.0 if arm else 0.0)


def set_mode_command(target_system: int, mode: tuple[int, int] = MODE_OFFBOARD) -> Outgoing:
    """COMMAND_LONG MAV_CMD_DO_SET_MODE in PX4's encoding (param2 main mode, param3 sub mode)."""
    return command_long(target_system, CMD_DO_SET_MODE, mavlink2.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, mode[0], mode[1])


def command_ack(command: int, result: int, target_system: int, target_component: int, reason: int = 0) -> Outgoing:
    """COMMAND_ACK; `reason` goes in result_param2 (documented per refusal in sim_bridge/vehicle.py)."""
    return "COMMAND_ACK", dict(command=command, result=result, progress=0, result_param2=reason,
                               target_system=target_system, target_component=target_component)


def attitude_target(target_system: int, t_ms: int, q_ned_frd: Sequence[float], thrust: float) -> Outgoing:
    """SET_ATTITUDE_TARGET: NED/FRD attitude quaternion (frames.wire_quats_of_rots) and collective thrust in
    [0, 1] of max_thrust (frames.normalized_thrust); body rates ignored."""
    return "SET_ATTITUDE_TARGET", dict(time_boot_ms=t_ms, target_system=target_system,
                                       target_component=VEHICLE_COMPONENT, type_mask=IGNORE_BODY_RATES, q=q_ned_frd,
                                       body_roll_rate=0.0, body_pitch_rate=0.0, body_yaw_rate=0.0, thrust=thrust)


@dataclass(frozen=True)
class AttitudeTarget:
    """A SET_ATTITUDE_TARGET in the project's frames; None where type_mask says ignore."""

    t_ms: int
    rotation: Array | None
    thrust_n: float | None
    body_rates: Array | None


def attitude_target_to_enu(f: dict[str, Any], max_thrust_n: float) -> AttitudeTarget:
    """Decode SET_ATTITUDE_TARGET fields, honouring type_mask (rates, thrust and attitude may each be ignored).

    What no autopilot can fly is not taken: a non-finite or near-zero quaternion and a non-finite thrust are
    ignored (the previous value is kept), thrust is clipped to [0, 1], and body rates are clipped to PX4's
    MC_*RATE_MAX (non-finite: zero), since a feed-forward of 1000 rad/s drives the simulation to NaN.
    """
    mask = int(f["type_mask"])
    q = f["q"]
    norm = math.sqrt(sum(c * c for c in q))
    rotation = thrust = None
    if not mask & IGNORE_ATTITUDE and math.isfinite(norm) and norm > 0.5:
        rotation = rot_of_wire_quat(np.array(q))
    if not mask & IGNORE_THRUST and math.isfinite(f["thrust"]):
        thrust = min(max(float(f["thrust"]), 0.0), 1.0) * max_thrust_n
    rates = None
    if mask & IGNORE_BODY_RATES != IGNORE_BODY_RATES:
        raw = [f["body_roll_rate"], f["body_pitch_rate"], f["body_yaw_rate"]]
        rates = flu_to_frd([0.0 if mask & (1 << i) or not math.isfinite(v) else min(max(v, -top), top)
                            for i, (v, top) in enumerate(zip(raw, MAX_BODY_RATES))])
    return AttitudeTarget(int(f["time_boot_ms"]), rotation, thrust, rates)


