"""MAVLink 2 message signing: the run's key file, signatures, and the receiver's checks.

A signed frame sets incompatibility flag 0x01 and ends with 13 bytes: link id (1), timestamp (6, in
10 us units since 2015-01-01 UTC, little-endian) and the first 6 bytes of
sha256(key + header + payload + CRC + link id + timestamp). A receiver accepts a frame only when the
signature matches its key and the timestamp is newer than the last one of the same stream (link id,
system, component); a stream's first frame may be at most a minute old. That is the MAVLink 2 signing
specification, and pymavlink's own signer and checker agree with this module (tested both ways).

The key: 32 random bytes made per run with `secrets`, in a file of mode 0600 beside the run; never
printed or logged. `fly` makes it and hands its path to the sim bridge and the onboard.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import secrets
import stat
import struct
import sys
import time
from pathlib import Path
from typing import Any

from ..errors import UserError

KEY_BYTES = 32
SIGNED_FLAG = 0x01
SIGNATURE_BYTES = 13  # link id, timestamp, signature
EPOCH_2015 = 1420070400  # s, Unix time of 2015-01-01 00:00:00 UTC
UNITS_PER_S = 100_000  # timestamp units (10 us)
NEW_STREAM_AGE = 60 * UNITS_PER_S  # oldest first timestamp a new stream may start with
UNSIGNED, BAD_SIGNATURE, REPLAYED = "unsigned", "bad_signature", "replayed"  # why a frame is refused
KEY_FILE = "mavlink_signing.key"
_HEAD = struct.Struct("<BQ")  # link id, timestamp (its low 6 bytes are the block's)


def now_units() -> int:
    """The signing clock now."""
    return int((time.time() - EPOCH_2015) * UNITS_PER_S)


def create_key_file(path: Path) -> Path:
    """A new random key in `path`, created with mode 0600 (refused if the file exists)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "wb") as f:
        f.write(secrets.token_bytes(KEY_BYTES))
    return path


def read_key_file(path: str | Path) -> bytes:
    """The key in `path`: a regular file of exactly KEY_BYTES bytes that only its owner can read."""
    p = Path(path)
    try:
        st = p.stat()
    except OSError as exc:
        raise UserError(f"{p}: cannot read the MAVLink signing key ({exc.strerror}); give the key file `fly` "
                        f"made ({KEY_FILE} in the run directory), or --no-signing") from None
    if not stat.S_ISREG(st.st_mode) or st.st_size != KEY_BYTES:
        raise UserError(f"{p}: a MAVLink signing key is a regular file of exactly {KEY_BYTES} bytes")
    if st.st_mode & 0o077:
        raise UserError(f"{p}: the MAVLink signing key is readable by others (mode {stat.S_IMODE(st.st_mode):o}); "
                        f"`chmod 600 {p}` and try again")
    return p.read_bytes()


def signature_block(keyed: Any, link_id: int, timestamp: int, signed_part: bytes) -> bytes:
    """The 13 bytes that end a signed frame whose header, payload and CRC are `signed_part`; `keyed` is
    hashlib.sha256(key), copied for each frame (cheaper than hashing the key again)."""
    head = _HEAD.pack(link_id, timestamp)[:7]
    h = keyed.copy()
    h.update(signed_part)
    h.update(head)
    return head + h.digest()[:6]


class Signer:
    """One link end's outgoing signatures: a key, a link id and a timestamp that only grows. The stamp follows the
    wall clock at each `catch_up` (once a datagram) and grows by one per frame in between."""

    def __init__(self, key: bytes, link_id: int) -> None:
        self.keyed, self.link_id = hashlib.sha256(key), link_id
        self.timestamp = now_units()

    def catch_up(self) -> None:
        """Bring the stamp up to the wall clock (it never goes back)."""
        self.timestamp = max(self.timestamp, now_units())

    def next_timestamp(self) -> int:
        """One past the last stamp."""
        self.timestamp += 1
        return self.timestamp

    def sign(self, frame: bytes) -> bytes:
        """A frame packed with the signed flag, with its signature block."""
        return frame + signature_block(self.keyed, self.link_id, self.next_timestamp(), frame)


class Verifier:
    """A receiver's checks of signed frames under one key, with each stream's newest timestamp."""

    def __init__(self, key: bytes) -> None:
        self.keyed = hashlib.sha256(key)
        self.newest: dict[tuple[int, int, int], int] = {}

    def refusal(self, frame: bytes) -> str | None:
        """Why `frame` (a whole MAVLink 2 frame) is refused, or None when it is signed by the key and new."""
        if len(frame) < 12 + SIGNATURE_BYTES or frame[0] != 0xFD or not frame[2] & SIGNED_FLAG:
            return UNSIGNED
        block = frame[-SIGNATURE_BYTES:]
        link_id, timestamp = block[0], int.from_bytes(block[1:7], "little")
        if signature_block(self.keyed, link_id, timestamp, frame[:-SIGNATURE_BYTES]) != block:
            return BAD_SIGNATURE
        stream = (link_id, frame[5], frame[6])
        last = self.newest.get(stream)
        if (last is not None and timestamp <= last) or (last is None and timestamp < now_units() - NEW_STREAM_AGE):
            return REPLAYED
        self.newest[stream] = timestamp
        return None


def add_signing_arguments(p: argparse.ArgumentParser) -> None:
    """--signing-key FILE | --no-signing, for the sim bridge and the onboard (one of them is required)."""
    group = p.add_mutually_exclusive_group()
    group.add_argument("--signing-key", metavar="FILE", help=f"sign and check every MAVLink frame on the links "
                       f"between onboard and vehicles with this key ({KEY_BYTES} bytes, mode 0600; `fly` makes "
                       f"{KEY_FILE} in the run directory)")
    group.add_argument("--no-signing", action="store_true", help="unsigned MAVLink, for stock tools that cannot "
                       "sign: anyone on the network can then command the vehicles")


def signing_key_from(args: argparse.Namespace, prog: str) -> bytes | None:
    """The key the arguments name (None with --no-signing, after a warning on stderr)."""
    if args.no_signing:
        print(f"{prog}: warning: MAVLink signing is off (--no-signing): any sender can command the vehicles",
              file=sys.stderr, flush=True)
        return None
    if args.signing_key is None:
        raise UserError(f"{prog}: MAVLink signing is on by default: give --signing-key FILE (the {KEY_FILE} that "
                        "`fly` makes in its run directory, or any file of 32 random bytes, mode 0600), or "
                        "--no-signing")
    return read_key_file(args.signing_key)
