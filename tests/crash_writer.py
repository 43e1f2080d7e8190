"""A child for the crash test: the run recorder writing ground truth until told it has written `count`, then
idling until it is killed (SIGKILL, so the MCAP never gets its footer).

usage: python tests/crash_writer.py OUT.mcap MISSION.toml COUNT
Prints "written N" once the recorder has handed N messages to the writer, then sleeps.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from test_recorder import free_endpoint, wait_for

from cable_lift_common.wire import messages, topics
from cable_lift_common.wire.zenoh_session import open_session, reliable_publisher
from ground_station.runtime.recorder import Recorder


def truth(k: int) -> bytes:
    """A complete GroundTruth of tick k (1 kHz): the payload moving along x under three hanging cables."""
    t = k / 1000.0
    return messages.encode("GroundTruth", t=t, tick=k, released=True, payload_position=[5.0 + t, 5.0, 5.0],
                           payload_velocity=[1.0, 0.0, 0.0], payload_quaternion_wxyz=[1.0, 0.0, 0.0, 0.0],
                           payload_omega=[0.0] * 3, cable_directions=[0.0, 0.0, 1.0] * 3, cable_omegas=[0.0] * 9,
                           tensions=[10.0, 11.0, 12.0], uav_positions=[5.0 + t, 5.0, 6.0] * 3,
                           uav_velocities=[1.0, 0.0, 0.0] * 3, uav_quaternions_wxyz=[1.0, 0.0, 0.0, 0.0] * 3,
                           uav_omegas=[0.0] * 9, thrusts=[20.0] * 3)


def main() -> None:
    out, mission, count = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
    endpoint = free_endpoint()
    listener, talker = open_session(listen=[endpoint]), open_session(connect=[endpoint])
    recorder = Recorder(out, listener, metadata={"mission": mission.stem, "mode": "lockstep"})
    recorder.write_mission(mission.read_text(encoding="utf-8"), path=str(mission))
    truth_pub = reliable_publisher(talker, topics.TRUTH)
    wait_for(lambda: truth_pub.matching_status.matching, "the recorder's subscription")
    k = 0
    while sum(recorder.counts().values()) < count:  # each tick: /sim/truth and /tf
        ks = range(k, k + topics.BATCH_TICKS)
        truth_pub.put(messages.encode_batch("GroundTruthBatch", ks[-1] / 1000.0, [truth(j) for j in ks]))
        k += topics.BATCH_TICKS
        if k % 2000 == 0:
            wait_for(lambda: sum(recorder.counts().values()) >= 2 * k - 2000, "the writer to keep up", 30.0)
    written = -1
    while written != sum(recorder.counts().values()):  # settled: nothing is in flight any more
        written = sum(recorder.counts().values())
        time.sleep(0.3)
    print(f"written {written}", flush=True)
    time.sleep(600)


if __name__ == "__main__":
    main()
