"""The shared trajectory file: round trip, exact evaluation, interpolation, refusal, and no ground_station import."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from cable_lift_common.reference import PayloadReference
from cable_lift_common.so3 import exp_so3, rotation_error_angle
from cable_lift_common.trajectory_file import PiecewisePolynomial, Trajectory

from conftest import REPO


def _trajectory() -> Trajectory:
    rng = np.random.default_rng(3)
    poly = PiecewisePolynomial(rng.normal(size=(3, 10, 3)), np.array([1.5, 2.0, 0.5]))
    t = np.linspace(0.0, poly.duration, 41)
    rot = exp_so3(np.outer(t, [0.0, 0.0, 0.2]))  # yaw rate 0.2 rad/s
    forces = rng.normal(size=(len(t), 3, 3)) + np.array([0.0, 0.0, 16.0])
    samples = {"t": t, "position": poly.evaluate(t), "velocity": poly.evaluate(t, 1),
               "acceleration": poly.evaluate(t, 2), "jerk": poly.evaluate(t, 3), "snap": poly.evaluate(t, 4),
               "rotation": rot, "angular_velocity": np.tile([0.0, 0.0, 0.2], (len(t), 1)),
               "angular_acceleration": np.zeros((len(t), 3)), "cable_forces": forces}
    return Trajectory(poly, samples, {"mission": "unit", "rate_hz": 10.0})


def test_round_trip_and_protocol(tmp_path) -> None:
    traj = _trajectory()
    path = traj.save(tmp_path / "trajectory.npz")
    back = Trajectory.load(path)
    ref: PayloadReference = back  # the protocol's two members exist and behave
    assert ref.sample(0.0).t == 0.0
    assert back.duration == pytest.approx(traj.duration)
    assert back.header["format"] == "cable-lift-trajectory" and back.header["mission"] == "unit"
    np.testing.assert_array_equal(back.poly.coefficients, traj.poly.coefficients)
    for key, value in traj.samples.items():
        np.testing.assert_array_equal(back.samples[key], value)


def test_sample_is_exact_polynomial_and_interpolates() -> None:
    traj = _trajectory()
    t = 1.7345  # between stored samples
    sp_ = traj.sample(t)
    for order, got in enumerate([sp_.position, sp_.velocity, sp_.acceleration, sp_.jerk, sp_.snap]):
        np.testing.assert_allclose(got, traj.poly.evaluate(t, order)[0], rtol=1e-12)
    assert rotation_error_angle(sp_.rotation, exp_so3([0.0, 0.0, 0.2 * t])) < 1e-9  # geodesic interpolation
    k = 10
    np.testing.assert_allclose(traj.sample(traj.samples["t"][k]).cable_forces, traj.samples["cable_forces"][k])
    end = traj.sample(traj.duration + 5.0)
    assert end.t == pytest.approx(traj.duration)
    np.testing.assert_allclose(end.position, traj.poly.evaluate(traj.duration)[0])


def test_refuses_other_files(tmp_path) -> None:
    bad = tmp_path / "bad.npz"
    np.savez(bad, header=np.array(json.dumps({"format": "something-else", "version": 1})))
    with pytest.raises(ValueError, match="not a cable-lift-trajectory"):
        Trajectory.load(bad)
    with pytest.raises(ValueError, match="lacks"):
        Trajectory(_trajectory().poly, {"t": np.zeros(2)}, {})
    single = tmp_path / "single.npy"  # np.load gives an array, not an archive
    np.save(single, np.zeros(3))
    with pytest.raises(ValueError, match="a single array, not a cable-lift-trajectory archive"):
        Trajectory.load(single)


def test_reader_does_not_import_ground_station() -> None:
    code = ("import sys, cable_lift_common.trajectory_file; "
            "sys.exit(1 if any(m.startswith('ground_station') for m in sys.modules) else 0)")
    assert subprocess.run([sys.executable, "-c", code], cwd=REPO).returncode == 0


def test_fast_derivatives_match_the_vector_evaluation():
    rng = np.random.default_rng(4)
    poly = PiecewisePolynomial(rng.normal(size=(4, 10, 3)), np.array([1.0, 2.5, 0.7, 4.0]))
    for t in np.concatenate([rng.uniform(-1, 9.5, 50), poly.knots]):
        fast = poly.derivatives_at(t)
        for order in range(5):
            np.testing.assert_allclose(fast[order], poly.evaluate(t, order)[0], rtol=1e-12, atol=1e-12)


def test_a_one_segment_trajectory_round_trips(tmp_path) -> None:
    """S = 1 is a trajectory (a straight rest-to-rest hop): saved, loaded and sampled like any other."""
    rng = np.random.default_rng(4)
    poly = PiecewisePolynomial(rng.normal(size=(1, 10, 3)), np.array([2.5]))
    t = np.linspace(0.0, 2.5, 11)
    samples = {"t": t, "position": poly.evaluate(t), "velocity": poly.evaluate(t, 1),
               "acceleration": poly.evaluate(t, 2), "jerk": poly.evaluate(t, 3), "snap": poly.evaluate(t, 4),
               "rotation": np.tile(np.eye(3), (len(t), 1, 1)), "angular_velocity": np.zeros((len(t), 3)),
               "angular_acceleration": np.zeros((len(t), 3)), "cable_forces": np.full((len(t), 3, 3), 16.0)}
    back = Trajectory.load(Trajectory(poly, samples, {"mission": "hop"}).save(str(tmp_path / "hop.npz")))  # a str
    np.testing.assert_array_equal(back.poly.coefficients, poly.coefficients)
    np.testing.assert_allclose(back.sample(1.3).position, poly.evaluate(1.3)[0], rtol=1e-12)


def test_every_sampled_array_of_the_wrong_shape_is_refused() -> None:
    """Each sampled key is checked against (N,) + its own tail; one row short or a 2-vector instead of 3 fails."""
    good = _trajectory()
    for key in ("position", "velocity", "acceleration", "jerk", "snap", "rotation", "angular_velocity",
                "angular_acceleration", "cable_forces"):
        for bad in (good.samples[key][:-1], good.samples[key][..., :2]):
            samples = dict(good.samples, **{key: bad})
            with pytest.raises(ValueError, match=key):
                Trajectory(good.poly, samples, {})


def test_sampling_in_the_last_interval_interpolates_its_two_samples() -> None:
    """Between the last two stored samples the rates and forces are their linear interpolation (not an earlier
    interval's extrapolation)."""
    traj = _trajectory()
    ts, forces = traj.samples["t"], traj.samples["cable_forces"]
    t = 0.25 * ts[-2] + 0.75 * ts[-1]
    np.testing.assert_allclose(traj.sample(t).cable_forces, 0.25 * forces[-2] + 0.75 * forces[-1], rtol=1e-12)
    t = 0.5 * (ts[-3] + ts[-2])
    np.testing.assert_allclose(traj.sample(t).cable_forces, 0.5 * (forces[-3] + forces[-2]), rtol=1e-12)


def test_a_file_of_another_version_is_refused(tmp_path) -> None:
    """The same format with version 2 (or none) is not read as version 1: a reader refuses what it does not know."""
    path = _trajectory().save(tmp_path / "t.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: np.array(data[k]) for k in data.files}
    header = json.loads(str(arrays["header"]))
    for version in (2, None):
        arrays["header"] = np.array(json.dumps({**header, "version": version}))
        np.savez(tmp_path / "other.npz", **arrays)
        with pytest.raises(ValueError, match="version 1"):
            Trajectory.load(tmp_path / "other.npz")
    arrays["header"] = np.array(json.dumps(header))
    np.savez(tmp_path / "same.npz", **arrays)
    assert Trajectory.load(tmp_path / "same.npz").duration == pytest.approx(_trajectory().duration)


def test_sample_times_that_are_not_one_vector_are_refused() -> None:
    """t must be (N,) with N >= 1: none, or a column, is refused by name before any other sampled key."""
    good = _trajectory()
    for bad in (good.samples["t"][:0], good.samples["t"][:, None]):
        with pytest.raises(ValueError, match="sample times"):
            Trajectory(good.poly, dict(good.samples, t=bad), {})


def test_sampling_past_the_last_stored_sample_holds_it() -> None:
    """A file whose samples stop before the polynomial's end: rates and forces hold the last sample's values
    there (no extrapolation from the last interval); position still follows the polynomial."""
    good = _trajectory()
    keep = good.samples["t"] <= good.duration - 0.4
    samples = {k: v[keep] for k, v in good.samples.items()}
    traj = Trajectory(good.poly, samples, {})
    sp = traj.sample(good.duration)
    np.testing.assert_array_equal(sp.cable_forces, samples["cable_forces"][-1])
    np.testing.assert_allclose(sp.position, good.poly.evaluate(np.array([good.duration]))[0], rtol=1e-12)


def test_polynomial_arrays_that_do_not_form_one_trajectory_are_refused() -> None:
    """Coefficients must be (S, n+1, 3) with n >= 1 and durations (S,), every duration positive (zero included); a
    straight line per segment (n = 1) is the least that forms one."""
    good = _trajectory()
    c, d = good.poly.coefficients, good.poly.durations
    for coefficients, durations, words in ((c[..., :2], d, "do not form"), (c, d[:-1], "do not form"),
                                           (c[:, :1], d, "do not form"),
                                           (c, np.array([1.5, 0.0, 0.5]), "durations positive")):
        with pytest.raises(ValueError, match=words):
            Trajectory(PiecewisePolynomial(coefficients, durations), good.samples, {})
    assert Trajectory(PiecewisePolynomial(c[:, :2], d), good.samples, {}).header["degree"] == 1


def test_a_file_with_one_sample_gives_that_sample_everywhere() -> None:
    """One stored sample (N = 1): there is no interval to interpolate in, so every time gets that sample."""
    good = _trajectory()
    one = {k: v[:1] for k, v in good.samples.items()}
    for t in (0.0, 0.7):  # at the sample's own time too, where a zero-length interval would give 0 / 0
        sp = Trajectory(good.poly, one, {}).sample(t)
        np.testing.assert_array_equal(sp.cable_forces, one["cable_forces"][0])
        np.testing.assert_array_equal(sp.angular_velocity, one["angular_velocity"][0])


def test_load_for_mission_returns_a_matching_file_and_refuses_other_cables_or_missions(tmp_path,
                                                                                      quick_mission) -> None:
    """load_for_mission gives the trajectory of a file planned for this mission (its cables and name), and refuses
    one planned for another cable count or another mission with a UserError that names the fix; saving into a
    directory that does not exist yet creates it."""
    from cable_lift_common.errors import UserError
    from cable_lift_common.trajectory_file import load_for_mission

    traj = _trajectory()
    traj.header.update(cables=quick_mission.system.n, mission=quick_mission.name)
    good = traj.save(tmp_path / "new" / "dir" / "trajectory.npz")
    loaded = load_for_mission(good, quick_mission)
    np.testing.assert_array_equal(loaded.poly.coefficients, traj.poly.coefficients)
    two_cables = {**traj.samples, "cable_forces": traj.samples["cable_forces"][:, :2]}
    for samples, header, words in ((two_cables, {"cables": 2}, "plans 2 cables"),
                                   (traj.samples, {"mission": "other"}, "planned for mission 'other'")):
        other = Trajectory(traj.poly, samples, {**traj.header, **header}).save(tmp_path / f"{words[:5]}.npz")
        with pytest.raises(UserError, match=words) as refused:
            load_for_mission(other, quick_mission)
        assert "plan it again for this mission" in str(refused.value)


def test_load_for_mission_refuses_an_archive_that_lacks_a_part_or_holds_the_wrong_kind(tmp_path,
                                                                                      quick_mission) -> None:
    """An .npz without the header, or with a header but no coefficients (numpy raises KeyError for a missing
    member), with a header that is not a JSON object, or with text for coefficients (numpy's TypeError), is refused
    as not a Stage II trajectory file; the path may be a str, as the CLI hands it."""
    from cable_lift_common.errors import UserError
    from cable_lift_common.trajectory_file import load_for_mission

    traj = _trajectory()
    traj.header.update(cables=quick_mission.system.n, mission=quick_mission.name)
    good = traj.save(tmp_path / "good.npz")
    assert load_for_mission(str(good), quick_mission).duration == traj.duration
    whole = dict(np.load(good))
    for name, parts in (("no_header", {"durations": traj.poly.durations}),
                        ("no_coefficients", {"header": np.array(json.dumps(traj.header))}),
                        ("header_a_list", {**whole, "header": np.array("[1, 2]")}),
                        ("text_coefficients", {**whole, "coefficients": np.full(whole["coefficients"].shape, "a")})):
        path = tmp_path / f"{name}.npz"
        np.savez(path, **parts)
        with pytest.raises(UserError, match="is not a Stage II trajectory file"):
            load_for_mission(str(path), quick_mission)
