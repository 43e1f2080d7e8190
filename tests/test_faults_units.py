"""The fault layer's pieces on their own: the simulated radio, held telemetry, chunk limits, the failsafe sequence,
the [faults] rules (docs/design.md, "Faults")."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import REPO

from cable_lift_common.analytic_reference import AnalyticReference, Line
from cable_lift_common.frames import wire_rows
from cable_lift_common.mission import MissionError, load_mission, mission_from_text
from cable_lift_common.params.faults import ChunkFault, FaultsParams, LinkFault
from cable_lift_common.wire import mavlink as mav
from cable_lift_common.wire.messages import decode
from cable_lift_common.wire.setpoint_stream import encode_chunks, sample_reference
from ground_station.runtime.chunk_faults import corrupt_chunk
from onboard.sequence import MissionSequence, State, VehicleView
from onboard.setpoint_buffer import SetpointBuffer
from onboard.setpoint_limits import SetpointLimits
from onboard.telemetry import TickAssembler, estimate_from
from sim_bridge.radio import COMMANDS, TELEMETRY, Radio

QUICK = REPO / "missions" / "quick_small.toml"
RATE = 100.0


def radio(*faults: LinkFault, seed: int = 3, direction: str = TELEMETRY) -> Radio:
    r = Radio.for_link(FaultsParams(seed=seed, link=faults), 1, 2, direction, RATE)
    assert r is not None
    return r


def run_radio(r: Radio, ticks: int, per_tick: int = 4) -> list[list[bytes]]:
    """Frames delivered at each tick when `per_tick` numbered frames go in every tick."""
    return [r.transmit(k, [f"{k}:{i}".encode() for i in range(per_tick)]) for k in range(ticks)]


def test_radio_only_concerns_its_vehicle_and_direction():
    faults = FaultsParams(link=(LinkFault(vehicle=2, direction="commands", drop=0.5),))
    assert Radio.for_link(faults, 1, 2, TELEMETRY, RATE) is None
    assert Radio.for_link(faults, 0, 1, COMMANDS, RATE) is None
    assert Radio.for_link(faults, 1, 2, COMMANDS, RATE) is not None
    every = FaultsParams(link=(LinkFault(vehicle=0, direction="both", drop=0.5),))
    assert all(Radio.for_link(every, k, k + 1, d, RATE) for k in range(3) for d in (TELEMETRY, COMMANDS))


def test_radio_drops_at_its_rate_reproducibly_and_only_inside_its_window():
    fault = LinkFault(drop=0.2, start_s=1.0, end_s=9.0)
    a, b = run_radio(radio(fault), 1000), run_radio(radio(fault), 1000)
    assert a == b  # the same seed: the same flight
    assert run_radio(radio(fault, seed=4), 1000) != a
    outside = [frames for k, frames in enumerate(a) if not 100 <= k < 900]
    assert all(len(f) == 4 for f in outside)
    lost = 4 * 800 - sum(len(f) for f in a[100:900])
    assert 0.17 < lost / 3200 < 0.23  # binomial: sd 0.007


def test_a_cut_loses_every_frame_of_its_window_and_nothing_else():
    r = radio(LinkFault(cut=True, start_s=0.5, end_s=0.6))
    out = run_radio(r, 100)
    assert [len(f) for f in out[50:60]] == [0] * 10 and all(len(f) == 4 for f in out[:50] + out[60:])
    assert r.counters.dropped == 40 and r.counters.passed == 400


def test_delay_rounds_up_to_ticks_and_jitter_reorders():
    out = run_radio(radio(LinkFault(delay_s=0.02)), 10, per_tick=1)
    assert [f for f in out] == [[], [], [b"0:0"], [b"1:0"], [b"2:0"], [b"3:0"], [b"4:0"], [b"5:0"], [b"6:0"],
                                [b"7:0"]]
    out = run_radio(radio(LinkFault(delay_s=0.013)), 3, per_tick=1)
    assert out == [[], [b"0:0"], [b"1:0"]]  # 1.3 ticks: the nearest tick, one
    r = radio(LinkFault(jitter_s=0.05))
    frames = [f for tick in run_radio(r, 200, per_tick=1) for f in tick] + r.due(1000)
    order = [int(f.split(b":")[0]) for f in frames]
    assert sorted(order) == list(range(200)) and order != sorted(order)  # every frame arrives, out of order
    assert r.counters.delayed > 0 and r.counters.dropped == 0


def test_duplicates_arrive_twice():
    r = radio(LinkFault(duplicate=1.0))
    assert run_radio(r, 1, per_tick=2)[0] == [b"0:0", b"0:0", b"0:1", b"0:1"] and r.counters.duplicated == 2


def odometry_rows(payload: np.ndarray, uavs: np.ndarray, velocity: np.ndarray) -> dict[int, list[float]]:
    """The rows the onboard takes from ODOMETRY frames (packed and decoded for real) of level bodies here."""
    p = np.vstack([uavs, payload[None]])
    v = np.tile(velocity, (len(p), 1))
    rows = wire_rows(p, v, np.tile(np.eye(3), (len(p), 1, 1)), np.zeros_like(p)).tolist()
    link = mav.UdpLink(200, 191, ("127.0.0.1", 0))
    try:
        decoded = [mav.odometry_row(mav.decode_fields(link.pack(mav.odometry(0, r, mav.ESTIMATOR_MOCAP)))[1])[1]
                   for r in rows]
    finally:
        link.close()
    return {**{k: decoded[k] for k in range(len(uavs))}, -1: decoded[-1]}


def test_the_tracker_closes_a_tick_and_a_missing_vehicle_is_held_relative_to_the_payload():
    asm = TickAssembler(3)
    uavs = np.array([[1.0, 0.0, 2.0], [-0.5, 0.9, 2.0], [-0.5, -0.9, 2.0]])
    first = odometry_rows(np.zeros(3), uavs, np.array([0.5, 0.0, 0.0]))
    for k in (0, 1, 2, -1):
        asm.add(k, 10_000, first[k])
    [tick] = asm.complete()
    assert tick.held == {}
    moved = np.array([0.1, 0.05, -0.02])
    second = odometry_rows(moved, uavs + moved, np.array([0.6, 0.0, 0.0]))
    for k in (0, 2, -1):  # vehicle 2's row (index 1) is lost
        asm.add(k, 20_000, second[k])
    [tick] = asm.complete()
    assert set(tick.held) == {1} and tick.held[1][0] == pytest.approx(0.01)
    est = estimate_from(tick.parts, 3, tick.held)
    np.testing.assert_allclose(est.uav_positions[1], uavs[1] + moved, atol=1e-5)  # the cable's offset, held
    np.testing.assert_allclose(est.uav_velocities[1], [0.6, 0.0, 0.0], atol=1e-5)
    asm.add(1, 20_000, second[1])  # arriving after its tick was flown: ignored
    assert asm.complete() == []


def test_a_row_that_comes_after_its_tick_is_the_newest_to_hold_from():
    asm = TickAssembler(3)
    uavs = np.array([[1.0, 0.0, 2.0], [-0.5, 0.9, 2.0], [-0.5, -0.9, 2.0]])
    for stamp, x in ((10_000, 0.0), (20_000, 0.01), (30_000, 0.02)):
        rows = odometry_rows(np.array([x, 0.0, 0.0]), uavs + [x, 0.0, 0.0], np.zeros(3))
        for k in (0, 2, -1):  # vehicle 2's row is late every tick
            asm.add(k, stamp, rows[k])
        if stamp == 10_000:
            asm.add(1, stamp, rows[1])
        [tick] = asm.complete()
        late = rows[1]
    assert tick.held[1][0] == pytest.approx(0.02)  # held from tick 1
    asm.add(1, 30_000, late)  # tick 3's row arrives once tick 3 was flown
    rows = odometry_rows(np.array([0.03, 0.0, 0.0]), uavs + [0.03, 0.0, 0.0], np.zeros(3))
    for k in (0, 2, -1):
        asm.add(k, 40_000, rows[k])
    [tick] = asm.complete()
    assert tick.held[1][0] == pytest.approx(0.01)  # now held from tick 3


def test_a_vehicle_never_heard_is_flown_at_its_hover_place_and_ticks_without_the_tracker_are_dropped():
    asm = TickAssembler(3)
    payload = np.array([2.0, 1.0, 5.0])
    rows = odometry_rows(payload, np.eye(3), np.array([0.3, 0.0, 0.0]))
    for k in (0, 2):
        asm.add(k, 10_000, rows[k])
    assert asm.complete() == [] and not asm.closed_with_gaps  # no tracker row yet: the tick stays open
    asm.add(-1, 10_000, rows[-1])
    assert asm.closed_with_gaps
    [tick] = asm.complete()
    assert tick.held == {1: (pytest.approx(0.01), None)}
    offsets = np.array([[0.3, 0.0, 1.0], [-0.2, 0.2, 1.0], [-0.2, -0.2, 1.0]])
    est = estimate_from(tick.parts, 3, tick.held, offsets)
    np.testing.assert_allclose(est.uav_positions[1], payload + offsets[1], atol=1e-5)
    np.testing.assert_allclose(est.uav_velocities[1], [0.3, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(est.uav_positions[0], [1.0, 0.0, 0.0], atol=1e-5)  # the heard ones as they are
    for k in (0, 1, 2):  # tick 2 without its tracker row, then tick 3 whole
        asm.add(k, 20_000, rows[k])
    for k in (0, 1, 2, -1):
        asm.add(k, 30_000, rows[k])
    assert [t.stamp_us for t in asm.complete()] == [30_000]


@pytest.fixture(scope="module")
def mission_and_chunks():
    mission = load_mission(QUICK)
    ref = AnalyticReference([Line(mission.tracking_start, mission.tracking_start + [3.0, 0.0, 0.0])],
                            mission.system, 2.0, 1.0)
    return mission, encode_chunks(sample_reference(ref, RATE), 1.0, RATE)


@pytest.mark.parametrize("corruption, words", [
    ("bit_flip", ""), ("trajectory_id", "wrong trajectory id"), ("non_finite", "non-finite"),
    ("outside_workspace", "outside the workspace"), ("too_fast", "speed"), ("tension", "cable forces")])
def test_every_corrupted_chunk_is_refused_with_its_reason(mission_and_chunks, corruption, words):
    mission, (ident, data) = mission_and_chunks
    buf = SetpointBuffer(3, SetpointLimits.of(mission))
    assert decode("ChunkAck", buf.add(data[0])).accepted
    bad = corrupt_chunk(data[1], ChunkFault(index=1, corruption=corruption), mission)
    ack = decode("ChunkAck", buf.add(bad))
    assert not ack.accepted and words in ack.reason and buf.refused == 1
    assert ack.retry == (corruption == "bit_flip")  # only damage in transit is worth sending again
    assert not buf.covers(1.5)  # never flown
    assert buf.blocked == (corruption not in ("bit_flip", "trajectory_id"))  # a foreign chunk blocks nothing
    assert buf.wait_for(1.5, 0.0 if not buf.blocked else 5.0) == buf.blocked  # no wait for a refused chunk
    assert decode("ChunkAck", buf.add(data[1])).accepted  # the good chunk still goes in


def test_a_rotation_that_is_not_one_is_refused(mission_and_chunks):
    mission, (_, data) = mission_and_chunks
    from cable_lift_common.wire.setpoint_stream import decode_chunk

    samples = decode_chunk(data[0]).samples
    samples.columns["rotation"][3] *= 1.01
    assert "not a rotation" in SetpointLimits.of(mission).violation(samples)


def sequence_in_track(mission, data):
    buf = SetpointBuffer(3)
    for c in data:
        buf.add(c)
    seq = MissionSequence(mission.system, RATE, 1.0, 0.5, 2.0, 1.0, lambda p: (p - [0, 0, 1], "down 1 m"),
                          failsafe_hold_s=1.0)
    seq.start(buf.duration)
    tick = 0
    ok = [True] * 3
    while seq.state != State.TRACK:
        seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok))
        tick += 1
    return seq, buf, tick


def test_a_failsafe_brakes_along_the_path_holds_and_descends_once_every_vehicle_is_offboard(mission_and_chunks):
    mission, (_, data) = mission_and_chunks
    seq, buf, tick = sequence_in_track(mission, data)
    ok, lost = [True] * 3, [True, False, True]
    plans = []
    for _ in range(150):  # 1.5 s into the 3 m leg: moving at about 1.4 m/s
        plans.append(seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok)))
        tick += 1
    seq.request_failsafe("vehicle 2 left OFFBOARD")
    while seq.state != State.LANDING and tick < 2000:
        plans.append(seq.step(tick, buf.first(), buf.sample, buf.covers,
                              VehicleView(ok, ok, ok, "", lost if tick < 900 else ok)))
        tick += 1
    assert seq.state == State.LANDING and tick >= 900  # it waited for vehicle 2 to fly OFFBOARD again
    positions = np.array([p.setpoint.position for p in plans])
    velocities = np.array([p.setpoint.velocity for p in plans])
    steps = np.linalg.norm(np.diff(velocities, axis=0), axis=1) * RATE
    assert steps.max() < 1.05 * 1.0  # no velocity step: the braking's deceleration stays within a_max
    assert np.all(np.diff(positions[:, 0]) >= -1e-12)  # it stops along the leg, never backwards
    at_rest = [i for i, p in enumerate(plans) if i > 150 and not np.any(p.setpoint.velocity)]
    assert at_rest and np.allclose(positions[at_rest[0]:-1], positions[at_rest[0]])  # then holds
    retried = [p.offboard_to for p in plans if p.offboard_to]
    assert retried and all(r == [1] for r in retried)  # OFFBOARD asked again of vehicle 2 only


def test_braking_derivatives_are_those_of_the_time_scaled_path(mission_and_chunks):
    mission, (_, data) = mission_and_chunks
    seq, buf, tick = sequence_in_track(mission, data)
    for _ in range(120):
        seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(*[[True] * 3] * 3, "", [True] * 3))
        tick += 1
    seq.pending = "abort"
    sps = []
    for _ in range(60):
        sps.append(seq.step(tick, buf.first(), buf.sample, buf.covers,
                            VehicleView(*[[True] * 3] * 3, "", [True] * 3)).setpoint)
        tick += 1
    p = np.array([s.position for s in sps])
    v = np.array([s.velocity for s in sps])
    a = np.array([s.acceleration for s in sps])
    np.testing.assert_allclose((p[2:] - p[:-2]) * RATE / 2, v[1:-1], atol=2e-3)  # central differences
    np.testing.assert_allclose((v[2:] - v[:-2]) * RATE / 2, a[1:-1], atol=2e-2)
    j = np.array([s.jerk for s in sps])
    np.testing.assert_allclose((a[3:-1] - a[1:-3]) * RATE / 2, j[2:-2], atol=2e-2)  # inside the braking
    snap = np.array([s.snap for s in sps])
    np.testing.assert_allclose((j[4:-2] - j[2:-4]) * RATE / 2, snap[3:-3], atol=5e-2)


def with_faults(text: str) -> str:
    return QUICK.read_text() + "\n" + text


@pytest.mark.parametrize("faults, key, words", [
    ("[[faults.link]]\nvehicle = 4\ndrop = 0.1\n", "faults.link[0].vehicle", "does not exist"),
    ("[[faults.link]]\nstart_s = 5\nend_s = 4\ncut = true\n", "faults.link[0].end_s", "not after it begins"),
    ("[[faults.link]]\ndrop = 1.5\n", "faults.link[0].drop", "probability"),
    ("[[faults.link]]\ndirection = \"sideways\"\n", "faults.link[0].direction", "must be one of"),
    ("[[faults.process]]\nprocess = \"onboard\"\naction = \"kill\"\nat_s = 3\nfor_s = 1\n",
     "faults.process[0].for_s", "only a freeze"),
    ("[[faults.chunk]]\nindex = 2\ncorruption = \"gremlins\"\n", "faults.chunk[0].corruption", "must be one of"),
])
def test_broken_fault_rules_are_refused_naming_the_key(faults, key, words):
    with pytest.raises(MissionError) as err:
        mission_from_text(with_faults(faults), "faulty.toml")
    assert err.value.key == key and words in err.value.rule and err.value.line is not None


def test_a_valid_faults_section_loads():
    m = mission_from_text(with_faults("[faults]\nseed = 9\n[[faults.link]]\nvehicle = 2\ndirection = \"telemetry\"\n"
                                      "jitter_s = 0.02\n[[faults.process]]\nprocess = \"onboard\"\n"
                                      "action = \"freeze\"\nat_s = 4\nfor_s = 2\n"), "ok.toml")
    f = m.spec.faults
    assert f.seed == 9 and f.link[0].jitter_s == 0.02 and f.process[0].for_s == 2 and f.any
    assert not load_mission(QUICK).spec.faults.any


@pytest.mark.parametrize("s0, s1", [(1.0, 0.0), (0.0, 1.0), (0.6, 0.0)])  # a brake, a resumption, a brake mid-way
def test_a_time_warp_scales_the_attitude_rates_as_the_time_scaling_demands(mission_and_chunks, s0, s1):
    mission, _ = mission_and_chunks
    from cable_lift_common.reference import PayloadSetpoint
    from cable_lift_common.so3 import rot_z
    from onboard.sequence import TimeWarp

    def sample(tau: float) -> PayloadSetpoint:  # yaw 0.3 tau^2 about z, at rest otherwise
        z, forces = np.zeros(3), np.tile([0.0, 0.0, 16.0], (3, 1))
        return PayloadSetpoint(tau, z, z, z, z, z, rot_z(0.3 * tau * tau), np.array([0.0, 0.0, 0.6 * tau]),
                               np.array([0.0, 0.0, 0.6]), forces)

    seq = MissionSequence(mission.system, RATE, 1.0, 0.5, 2.0, 1.0, lambda p: (None, ""))
    seq.warp = TimeWarp(2.0, 0, 1.5, s0, s1)
    sps = [seq._warped_setpoint(k, sample) for k in range(100)]
    yaw = np.unwrap([np.arctan2(s.rotation[1, 0], s.rotation[0, 0]) for s in sps])
    w = np.array([s.angular_velocity[2] for s in sps])
    dw = np.array([s.angular_acceleration[2] for s in sps])
    np.testing.assert_allclose((yaw[2:] - yaw[:-2]) * RATE / 2, w[1:-1], atol=1e-4)
    np.testing.assert_allclose((w[2:] - w[:-2]) * RATE / 2, dw[1:-1], atol=1e-4)


def test_every_setpoint_the_onboard_flies_takes_the_one_compiled_control_kernel(mission_and_chunks):
    """A second specialization would compile in the middle of a flight (a landing once stalled lockstep 7 s)."""
    mission, (_, data) = mission_and_chunks
    from onboard.controller import CentralizedController
    from onboard.controller.law import control_kernel

    seq, buf, tick = sequence_in_track(mission, data)
    ok = [True] * 3
    plans = [seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok))]
    seq.pending = "abort"  # braking, then the hold
    plans += [seq.step(tick + k, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok))
              for k in range(1, 400)]
    landing = AnalyticReference([Line(mission.tracking_start, mission.tracking_start - [0, 0, 2.0])],
                                mission.system, 2.0, 1.0).sample(0.5)
    est = estimate_from(odometry_rows(mission.tracking_start, mission.tracking_start + np.eye(3), np.zeros(3)), 3)
    ctrl = CentralizedController(mission.system, mission.spec.controller)
    for sp in [p.setpoint for p in plans[::50]] + [landing, seq.hover_at(mission.tracking_start, np.eye(3))]:
        ctrl.step(est, sp)
    assert len(control_kernel.signatures) == 1, control_kernel.signatures


def test_a_time_warp_runs_its_rate_linearly_and_ends_exactly_at_s1():
    from onboard.sequence import TimeWarp

    brake = TimeWarp(3.0, 10, 2.0, 1.0, 0.0)  # tau = 3 + t - t^2 / 4 until t = 2
    assert brake.time_scale(0.0) == (3.0, 1.0, -0.5) and brake.time_scale(1.0) == (3.75, 0.5, -0.5)
    assert brake.time_scale(2.0) == (4.0, 0.0, 0.0) == brake.time_scale(7.0)  # at rest: the clock stands
    resume = TimeWarp(4.0, 0, 2.0, 0.0, 1.0)  # tau = 4 + t^2 / 4 until t = 2, then rate 1
    assert resume.time_scale(1.0) == (4.25, 0.5, 0.5) and resume.time_scale(3.0) == (6.0, 1.0, 0.0)


def test_a_lost_ground_station_flies_the_buffer_rests_at_its_end_and_resumes_when_back(mission_and_chunks):
    mission, (_, data) = mission_and_chunks
    buf = SetpointBuffer(3)
    for c in data[:2]:  # 2 s of the 3.5 s leg buffered when the ground station goes
        buf.add(c)
    seq = MissionSequence(mission.system, RATE, 1.0, 0.5, 2.0, 1.0, lambda p: (p - [0, 0, 1], "down 1 m"),
                          coverage=lambda: np.inf if buf.complete else buf.covered_until)
    seq.start(buf.duration)
    ok, tick, plans = [True] * 3, 0, []

    def step(ground: bool) -> None:
        nonlocal tick
        plans.append(seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok), ground))
        tick += 1

    while seq.state != State.TRACK:
        step(True)
    start = len(plans)
    while seq.state != State.PAUSED:
        step(False)
    paused_at = plans[-1].mission_time
    taus = np.arange(0.0, 2.0, 1.0 / RATE)  # flown on at full speed while the rest left room to brake at a_max / 2
    room = np.array([buf.covered_until - tau - np.linalg.norm(buf.sample(tau).velocity) / 0.5 / 2.0 for tau in taus])
    assert abs(paused_at - taus[np.argmax(room <= 1.5 / RATE)]) < 0.5 / RATE
    for _ in range(400):
        step(False)
    stop = seq.mission_time(tick)
    assert buf.covered_until - 2.0 / RATE <= stop <= buf.covered_until  # at rest where the stream ends
    assert not np.any(plans[-1].setpoint.velocity) and plans[-1].mission_time == stop
    for c in data[2:]:
        buf.add(c)
    step(False)
    assert seq.state == State.PAUSED  # the stream alone does not resume: the ground station must be back
    step(True)
    assert seq.state == State.TRACK and "ground station is back" in plans[-1].transitions[0]
    resumed = len(plans) - 1
    while seq.state != State.DONE:
        step(True)
    v = np.array([p.setpoint.velocity for p in plans[start:]])
    assert np.linalg.norm(np.diff(v, axis=0), axis=1).max() * RATE < 1.05  # no velocity step: within a_max
    taus = np.array([p.mission_time for p in plans[resumed:]])
    rate_one = np.flatnonzero(np.isclose(np.diff(taus), 1.0 / RATE, rtol=0, atol=1e-9))
    assert rate_one.size and np.all(np.diff(rate_one) == 1)  # sped up once, then the clock runs at rate 1 to the end
    late = plans[resumed + rate_one[0] + 5]
    np.testing.assert_allclose(late.setpoint.position, buf.sample(late.mission_time).position, atol=1e-12)
    np.testing.assert_allclose(late.setpoint.velocity, buf.sample(late.mission_time).velocity, atol=1e-12)


def test_a_ground_station_lost_with_no_stream_left_rests_where_it_ends_and_resumes_smoothly(mission_and_chunks):
    mission, (_, data) = mission_and_chunks
    buf = SetpointBuffer(3)
    buf.add(data[0])  # 1 s buffered: the flight runs out of stream while the ground station is still there
    seq = MissionSequence(mission.system, RATE, 1.0, 0.5, 2.0, 1.0, lambda p: (p - [0, 0, 1], "down 1 m"),
                          coverage=lambda: np.inf if buf.complete else buf.covered_until)
    seq.start(buf.duration)
    ok, tick = [True] * 3, 0
    while seq.state != State.TRACK:
        seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok))
        tick += 1
    for _ in range(150):  # an underrun: the clock stands at the stream's end
        plan = seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok), True)
        tick += 1
    assert plan.underrun and seq.state == State.TRACK
    plan = seq.step(tick, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok), False)
    tick += 1
    assert seq.state == State.PAUSED and "lost at the end of the buffered stream" in plan.transitions[0]
    assert abs(seq.mission_time(tick) - buf.covered_until) < 1e-9
    for c in data[1:]:
        buf.add(c)
    plans = [seq.step(tick + k, buf.first(), buf.sample, buf.covers, VehicleView(ok, ok, ok, "", ok), True)
             for k in range(300)]
    assert seq.state in (State.TRACK, State.DONE) and "ground station is back" in plans[0].transitions[0]
    v = np.array([p.setpoint.velocity for p in plans])
    # from rest, no velocity step: the ramp adds its 0.5 a_max to the path's own acceleration, which is a_max here
    assert np.linalg.norm(v[0]) == 0.0 and np.linalg.norm(np.diff(v, axis=0), axis=1).max() * RATE < 1.55


def test_a_child_stopped_for_the_lease_is_frozen_whatever_zenoh_says(tmp_path):
    """fly sees its own child's state: stopped (SIGSTOP) for FROZEN_S it is lost, before any lease could say so;
    continued, it is not."""
    import signal
    import subprocess
    import sys
    import time
    from types import SimpleNamespace

    from ground_station.runtime.children import Child
    from ground_station.runtime.sitl import FROZEN_S, SitlFlight

    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        flight = SimpleNamespace(children=SimpleNamespace(children=[Child("onboard", proc, tmp_path / "log")]))
        assert SitlFlight._frozen_child(flight) is None
        proc.send_signal(signal.SIGSTOP)
        stopped_at = time.monotonic()
        while SitlFlight._frozen_child(flight) is None and time.monotonic() < stopped_at + 10.0:
            time.sleep(0.05)
        assert SitlFlight._frozen_child(flight) is not None and time.monotonic() - stopped_at >= FROZEN_S
        proc.send_signal(signal.SIGCONT)
        time.sleep(0.1)
        assert SitlFlight._frozen_child(flight) is None
    finally:
        proc.kill()
        proc.wait()
