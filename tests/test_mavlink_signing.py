"""MAVLink 2 signing: our signer and checker against pymavlink's, every refusal reason, the key file's rules."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
from conftest import MISSIONS, REPO

from cable_lift_common.errors import UserError
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.mavlink_signing import (
    BAD_SIGNATURE,
    NEW_STREAM_AGE,
    REPLAYED,
    SIGNATURE_BYTES,
    UNSIGNED,
    Verifier,
    create_key_file,
    now_units,
    read_key_file,
)

KEY = bytes(range(32))


def pymavlink_parser(key: bytes | None):
    """pymavlink's own parser, checking signatures with `key` (and refusing unsigned frames) when given one."""
    parser = mav.mavlink2.MAVLink(None, srcSystem=0, srcComponent=0)
    parser.signing.secret_key = key
    return parser


def test_frames_we_sign_pass_pymavlink_s_check_and_frames_it_signs_pass_ours():
    before = now_units()
    link = mav.UdpLink(200, 191, ("127.0.0.1", 0), key=KEY, link_id=4)
    try:
        ours = [link.pack(mav.attitude_target(1, 1000, [1.0, 0.0, 0.0, 0.0], 0.5)),  # our packer
                link.pack(mav.statustext(mav.SEVERITY_INFO, "hello"))]  # pymavlink's packer, our stamps
    finally:
        link.close()
    parser = pymavlink_parser(KEY)
    for frame in ours:
        (msg,) = parser.parse_buffer(frame)
        assert msg.get_type() != "BAD_DATA" and msg._signed and frame[-SIGNATURE_BYTES] == 4
    stamps = [int.from_bytes(f[-12:-6], "little") for f in ours]
    assert stamps[1] > stamps[0] >= before  # the link's one clock, growing, from the wall clock on

    sender = mav.mavlink2.MAVLink(None, srcSystem=7, srcComponent=1)
    sender.signing.secret_key, sender.signing.sign_outgoing, sender.signing.timestamp = KEY, True, now_units()
    theirs = mav.mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(sender)
    assert Verifier(KEY).refusal(theirs) is None
    with pytest.raises(mav.mavlink2.MAVError, match="Invalid signature"):  # and pymavlink refuses a wrong key too
        pymavlink_parser(bytes(32)).parse_buffer(ours[0])


def test_every_refusal_reason_and_its_count():
    signing = mav.UdpLink(1, 1, ("127.0.0.1", 0), key=KEY)
    plain = mav.UdpLink(1, 1, ("127.0.0.1", 0))
    stranger = mav.UdpLink(1, 1, ("127.0.0.1", 0), key=bytes(32))
    receiver = mav.UdpLink(200, 191, ("127.0.0.1", 0), key=KEY)
    try:
        good, later = (signing.pack(mav.heartbeat(vehicle=True)) for _ in range(2))
        tampered = bytearray(signing.pack(mav.heartbeat(vehicle=True)))
        tampered[11] ^= 1
        assert [receiver.refusal(f) for f in (later, good, later, plain.pack(mav.heartbeat(vehicle=True)),
                                              stranger.pack(mav.heartbeat(vehicle=True)), bytes(tampered))] == [
            None, REPLAYED, REPLAYED, UNSIGNED, BAD_SIGNATURE, BAD_SIGNATURE]  # `good` is older than `later`
        assert receiver.counters.refused == {REPLAYED: 2, UNSIGNED: 1, BAD_SIGNATURE: 2}
        assert plain.refusal(good) is None  # a link without a key checks nothing
    finally:
        for link in (signing, plain, stranger, receiver):
            link.close()
    old = mav.mavlink2.MAVLink(None, srcSystem=9, srcComponent=1)  # a new stream that starts over a minute ago
    old.signing.secret_key, old.signing.sign_outgoing = KEY, True
    old.signing.timestamp = now_units() - NEW_STREAM_AGE - 100_000
    assert Verifier(KEY).refusal(mav.mavlink2.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(old)) == REPLAYED


def test_the_key_file_is_made_private_and_refused_when_it_is_not(tmp_path):
    path = create_key_file(tmp_path / "k")
    assert os.stat(path).st_mode & 0o777 == 0o600 and len(read_key_file(path)) == 32
    with pytest.raises(FileExistsError):
        create_key_file(path)  # never over an existing key
    os.chmod(path, 0o640)
    with pytest.raises(UserError, match="readable by others"):
        read_key_file(path)
    short = tmp_path / "short"
    short.write_bytes(b"x" * 31)
    os.chmod(short, 0o600)
    with pytest.raises(UserError, match="exactly 32 bytes"):
        read_key_file(short)
    with pytest.raises(UserError, match="cannot read"):
        read_key_file(tmp_path / "missing")


@pytest.mark.parametrize("program", ["sim_bridge", "onboard"])
def test_a_process_without_a_key_or_no_signing_is_refused_with_one_paragraph(program):
    proc = subprocess.run([sys.executable, "-m", program, str(MISSIONS / "quick_small.toml")], cwd=REPO,
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "--signing-key FILE" in proc.stderr and "--no-signing" in proc.stderr
    assert "Traceback" not in proc.stderr
