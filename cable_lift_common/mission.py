"""Mission files (missions/*.toml): schema, loading, validation and the models they define.

`load_mission(path)` parses the TOML, checks every key and rule (raising
`MissionError` with file, key path, line, rule and hint) and returns a `Mission`
with the world (`World`, forest included) and the system (`SystemParams`) built.
Units: metres, seconds, kilograms, newtons, degrees where the key says `_deg`.
Frame: ENU world (z up).
"""

from __future__ import annotations

import os
import re
import stat
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .params.controller import ControllerParams
from .params.faults import FaultsParams
from .params.planner import PlannerParams
from .params.runtime import RuntimeParams
from .params.simulation import SimulationParams
from .params.smoother import SmootherParams
from .schema import MissionError, Source, at_least, in_range, load_table, non_negative, param, positive
from .so3 import Array, quat_wxyz_to_rot, rot_z
from .system_model import (
    GRAVITY,
    SystemParams,
    UavParams,
    box_size_from_inertia,
    equilateral_attach_points,
    hover_equilibrium,
    system_radius,
)
from .world import Box, World, box_clearance

Vec3 = tuple[float, float, float]

PAPER_PAYLOAD_INERTIA: Vec3 = (0.6875, 0.59375, 0.78333)
PAPER_UAV_INERTIAS: tuple[Vec3, ...] = ((0.065, 0.030, 0.100), (0.052, 0.035, 0.095), (0.045, 0.048, 0.075))

# Ceilings checked at load (each sizes work or memory; the shipped missions are far below them):
MAX_OBSTACLES = 10_000  # explicit boxes plus forest cubes: the clearance grid and fcl hold one object each
_FOREST_TRIES = 200  # placements drawn per forest cube before it is skipped
_FOREST_GIVE_UP = 20  # cubes skipped in a row before the forest stops
MAX_UAVS = 16  # the allocation, the SOCP and the SITL carry one cable each; the paper flies three
MIN_SPEED = 0.01  # m/s, v_max: a slower flight lasts hours and its sampled reference grows as 1 / v_max
MIN_ACCEL = 0.01  # m/s^2, a_max, for the same reason (the speed ramps take v_max / a_max)
MAX_SPEED, MAX_ACCEL = 100.0, 100.0  # m/s, m/s^2: far beyond any cable-suspended payload
MIN_GOAL_DISTANCE = 1e-3  # m: start and goal closer than this leave nothing to plan (Stage I divides by it)
# A lower bound on the flight time (the straight line at v_max with its ramps, time_scale, settle time) sizes
# the reference (duration x output rate samples), the simulation (duration / physics_dt steps) and Stage II
# (duration / sample_interval samples); each gets a ceiling:
MAX_FLIGHT_S = 3600.0  # an hour of flight
MAX_REFERENCE_SAMPLES = 1_000_000  # ~40 floats each (state to snap, cable forces): ~320 MB
MAX_PHYSICS_STEPS = 50_000_000  # ~10 us each: minutes of wall time
MAX_SMOOTHER_SAMPLES = 10_000  # each adds a tension cone per cable and limit rows to the SOCP


# ------------------------------------------------------------------ sections
@dataclass(frozen=True)
class WorkspaceSpec:
    """Axis-aligned workspace box, ENU metres."""

    lower: Vec3 = param((0.0, 0.0, 0.0), doc="lower corner (x, y, z), m", hint="e.g. [0, 0, 0]")
    upper: Vec3 = param((50.0, 50.0, 15.0), doc="upper corner (x, y, z), m", hint="e.g. [50, 50, 15]")


@dataclass(frozen=True)
class BoxSpec:
    """One box obstacle: axis-aligned, or oriented by a yaw angle or a quaternion (w, x, y, z)."""

    center: Vec3 = param(doc="box centre (x, y, z), m", hint="e.g. center = [10, 10, 5]")
    size: Vec3 = param(doc="edge lengths along the box's own axes, m", check=positive,
                       hint="give three positive edge lengths, e.g. size = [2, 2, 4]")
    yaw_deg: float | None = param(None, doc="rotation about world z, deg", hint="e.g. yaw_deg = 30")
    quat_wxyz: tuple[float, ...] | None = param(None, doc="orientation quaternion (w, x, y, z)", length=4,
                                                hint="e.g. quat_wxyz = [1, 0, 0, 0]; give either yaw_deg or quat_wxyz")


@dataclass(frozen=True)
class ForestSpec:
    """Seeded generator of a cube forest: the same seed always gives the same cubes."""

    count: int = param(doc="number of cubes", check=in_range(0, 10_000), hint="e.g. count = 150")
    seed: int = param(0, doc="generator seed", check=at_least(0), hint="a non-negative integer")
    size_min: float = param(2.0, doc="smallest cube edge, m", check=positive, hint="e.g. 2.0")
    size_max: float = param(5.0, doc="largest cube edge, m", check=positive, hint="e.g. 5.0")
    keep_out: float = param(3.0, doc="radius of the cube-free spheres around start, goal and tracking start, m",
                            check=non_negative, hint="e.g. 3.0")
    random_yaw: bool = param(False, doc="give every cube a random yaw", hint="true or false")
    on_ground: bool = param(False, doc="stand cubes on the workspace floor instead of floating them",
                            hint="true or false")


@dataclass(frozen=True)
class ObstaclesSpec:
    """Explicit boxes plus an optional seeded forest."""

    box: tuple[BoxSpec, ...] = param((), doc="explicit box obstacles ([[obstacles.box]] tables)",
                                     max_length=MAX_OBSTACLES,
                                     hint=f"write each box as an [[obstacles.box]] table (at most {MAX_OBSTACLES}, "
                                          "like a forest's count)")
    forest: ForestSpec | None = param(None, doc="seeded cube forest ([obstacles.forest])",
                                      hint="see README, 'Mission files'")


@dataclass(frozen=True)
class PayloadSpec:
    """The rigid payload: a solid box whose size defaults to the one matching its inertia."""

    mass: float = param(5.0, doc="payload mass m0, kg (Table III)", check=positive, hint="e.g. mass = 5.0")
    inertia: Vec3 = param(PAPER_PAYLOAD_INERTIA, doc="principal moments J0 (xx, yy, zz), kg m^2 (Table III)",
                          hint="e.g. inertia = [0.6875, 0.59375, 0.78333]")
    inertia_products: Vec3 = param((0.0, 0.0, 0.0), doc="products of inertia (xy, xz, yz), kg m^2",
                                   hint="usually [0, 0, 0]")
    size: Vec3 | None = param(None, doc="box edges (x, y, z), m; default: the solid box with this inertia",
                              check=positive, hint="three positive edge lengths, e.g. [0.91, 1.03, 0.77]")
    attach_points: tuple[Vec3, ...] | None = param(
        None, doc="cable attach points rho_i in the payload frame, m; default: triangle on the top face",
        max_length=MAX_UAVS,
        hint="three non-collinear points, e.g. [[0, 0.38, 0.39], [-0.33, -0.19, 0.39], [0.33, -0.19, 0.39]]")


@dataclass(frozen=True)
class UavSpec:
    """One quadrotor."""

    mass: float = param(1.0, doc="UAV mass m_i, kg (Table III)", check=positive, hint="e.g. mass = 1.0")
    inertia: Vec3 = param((0.065, 0.030, 0.100), doc="principal moments J_i (xx, yy, zz), kg m^2",
                          hint="e.g. inertia = [0.065, 0.030, 0.100]")
    inertia_products: Vec3 = param((0.0, 0.0, 0.0), doc="products of inertia (xy, xz, yz), kg m^2",
                                   hint="usually [0, 0, 0]")
    max_thrust: float = param(60.0, doc="maximum collective thrust, N", check=positive, hint="e.g. 60")
    radius: float = param(0.25, doc="radius of the cylinder bounding the airframe, m", check=positive,
                          hint="e.g. 0.25")
    height: float = param(0.10, doc="height of that cylinder, m", check=positive, hint="e.g. 0.1")


def _paper_uavs() -> tuple[UavSpec, ...]:
    return tuple(UavSpec(inertia=j) for j in PAPER_UAV_INERTIAS)


@dataclass(frozen=True)
class CablesSpec:
    """Cable lengths (one per UAV) and the radius used for collision checks."""

    lengths: tuple[float, ...] = param((0.75, 0.75, 0.75), doc="cable lengths l_i, m (Table III)",
                                       check=positive, max_length=MAX_UAVS,
                                       hint="one positive length per UAV, e.g. [0.75, 0.75, 0.75]")
    radius: float = param(0.005, doc="cable radius for collision checks, m", check=positive, hint="e.g. 0.005")


@dataclass(frozen=True)
class SystemSpec:
    """Payload, UAVs (in attach-point order) and cables."""

    payload: PayloadSpec = param(factory=PayloadSpec, doc="[system.payload]", hint="see README")
    uav: tuple[UavSpec, ...] = param(factory=_paper_uavs, doc="[[system.uav]] tables, one per cable",
                                     max_length=MAX_UAVS, hint="write one [[system.uav]] table per UAV")
    cables: CablesSpec = param(factory=CablesSpec, doc="[system.cables]", hint="see README")


@dataclass(frozen=True)
class LimitsSpec:
    """Trajectory and tension limits (Section V of the paper)."""

    v_max: float = param(2.0, doc="payload speed bound, m/s", check=in_range(MIN_SPEED, MAX_SPEED),
                         hint="e.g. 2.0")
    a_max: float = param(1.0, doc="payload acceleration bound, m/s^2", check=in_range(MIN_ACCEL, MAX_ACCEL),
                         hint="e.g. 1.0")
    tension_min: float = param(1.0, doc="T_l, lower cable tension bound, N", check=non_negative, hint="e.g. 1.0")
    tension_max: float = param(35.0, doc="T_u, upper cable tension bound, N", check=positive, hint="e.g. 35")
    tilt_max_deg: float = param(22.0, doc="alpha_u, largest cable angle from vertical, deg",
                                check=in_range(0.0, 89.0, open_lo=True), hint="e.g. 22")
    payload_tilt_max_deg: float = param(10.0, doc="largest payload roll/pitch assumed for r_min, deg",
                                        check=in_range(0.0, 89.0), hint="e.g. 10")
    clearance_margin: float = param(0.0, doc="extra clearance added to r_min, m", check=non_negative,
                                    hint="e.g. 0.2")


@dataclass(frozen=True)
class TrackingSpec:
    """Where the payload actually is when tracking starts (defaults to the planner start)."""

    start: Vec3 | None = param(None, doc="payload position at t = 0, m", hint="e.g. start = [7, 3, 8]")


@dataclass(frozen=True)
class MissionSpec:
    """The whole mission file as written (before the world and system are built)."""

    start: Vec3 = param(doc="planner start (payload centre), m", hint="e.g. start = [6, 2, 10]")
    goal: Vec3 = param(doc="planner goal (payload centre), m", hint="e.g. goal = [40, 40, 5]")
    name: str = param("", doc="mission name (default: file name)", hint="a short name")
    description: str = param("", doc="one line about the mission", hint="free text")
    workspace: WorkspaceSpec = param(factory=WorkspaceSpec, doc="[workspace]", hint="see README")
    obstacles: ObstaclesSpec = param(factory=ObstaclesSpec, doc="[obstacles]", hint="see README")
    system: SystemSpec = param(factory=SystemSpec, doc="[system]", hint="see README")
    limits: LimitsSpec = param(factory=LimitsSpec, doc="[limits]", hint="see README")
    tracking: TrackingSpec = param(factory=TrackingSpec, doc="[tracking]", hint="see README")
    planner: PlannerParams = param(factory=PlannerParams, doc="[planner]", hint="see README")
    smoother: SmootherParams = param(factory=SmootherParams, doc="[smoother]", hint="see README")
    controller: ControllerParams = param(factory=ControllerParams, doc="[controller]", hint="see README")
    simulation: SimulationParams = param(factory=SimulationParams, doc="[simulation]", hint="see README")
    runtime: RuntimeParams = param(factory=RuntimeParams, doc="[runtime]", hint="see README")
    faults: FaultsParams = param(factory=FaultsParams, doc="[faults]", hint="see README, Faults")


# ------------------------------------------------------------------ mission
@dataclass
class Mission:
    """A validated mission: the spec as written plus the world and system it defines."""

    path: Path
    spec: MissionSpec
    world: World
    system: SystemParams
    warnings: list[str] = field(default_factory=list)

    @property
    def name(self) -> str:
        """Mission name: the `name` key, else the file stem."""
        return self.spec.name or self.path.stem

    @property
    def start(self) -> Array:
        """Planner start, ENU m."""
        return np.array(self.spec.start)

    @property
    def goal(self) -> Array:
        """Planner goal, ENU m."""
        return np.array(self.spec.goal)

    @property
    def tracking_start(self) -> Array:
        """Payload position when tracking starts, ENU m."""
        return np.array(self.spec.tracking.start if self.spec.tracking.start is not None else self.spec.start)

    @property
    def limits(self) -> LimitsSpec:
        """The [limits] section."""
        return self.spec.limits

    @cached_property
    def r_min(self) -> float:
        """System radius r_min (geometry at the tilt bounds) plus the clearance margin, m."""
        lim = self.spec.limits
        return system_radius(self.system, np.deg2rad(lim.tilt_max_deg), np.deg2rad(lim.payload_tilt_max_deg)) \
            + lim.clearance_margin


# The largest mission file read. The shipped missions are a few kB; the longest list allowed (10 000
# explicit boxes, schema.MAX_LIST_LENGTH) is about 0.8 MB of TOML. Bigger files are refused before reading,
# so a 50 MB file or a device is never read into memory.
MAX_MISSION_BYTES = 1 << 20  # 1 MiB


def read_mission_text(path: str | Path) -> str:
    """The text of a mission file: a regular file of at most MAX_MISSION_BYTES, UTF-8 (a BOM is allowed).

    The file is opened non-blocking and checked with fstat on the open descriptor, so a FIFO (which
    would block open() and read() forever), a device (/dev/zero never ends) or a directory is refused
    with a MissionError, and nothing swapped in between a check and the open can slip through."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0))
    except FileNotFoundError:
        raise MissionError(path, "", "file not found", "check the path; missions live in missions/*.toml") from None
    except OSError as exc:
        raise MissionError(path, "", f"cannot be read ({exc.strerror or exc})",
                           "give a readable UTF-8 TOML file") from None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            raise MissionError(path, "", f"is not a regular file (it is {_file_kind(st.st_mode)})",
                               "give the path of a mission .toml file, not a directory, pipe or device")
        if st.st_size > MAX_MISSION_BYTES:
            raise MissionError(path, "", f"is {st.st_size} bytes, more than the {MAX_MISSION_BYTES} bytes a "
                               "mission may have", "no mission needs more than 1 MiB (10 000 boxes fit in "
                               "less); use [obstacles.forest] for many cubes")
        with os.fdopen(fd, "rb", closefd=True) as fh:
            fd = -1
            data = fh.read(MAX_MISSION_BYTES + 1)  # the file may grow after fstat
    except OSError as exc:
        raise MissionError(path, "", f"cannot be read ({exc.strerror or exc})",
                           "give a readable UTF-8 TOML file") from None
    finally:
        if fd >= 0:
            os.close(fd)
    if len(data) > MAX_MISSION_BYTES:
        raise MissionError(path, "", f"is more than the {MAX_MISSION_BYTES} bytes a mission may have",
                           "no mission needs more than 1 MiB; use [obstacles.forest] for many cubes")
    try:
        return data.decode("utf-8-sig")  # utf-8-sig: a leading byte-order mark is dropped
    except UnicodeDecodeError as exc:
        raise MissionError(path, "", f"is not UTF-8 text ({exc.reason} at byte {exc.start})",
                           "save the mission as UTF-8 TOML") from None


def _file_kind(mode: int) -> str:
    """What a non-regular file is, for the error that refuses it."""
    for test, name in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return f"a file of type {stat.S_IFMT(mode):#o}"


def load_mission(path: str | Path) -> Mission:
    """Read, validate and build a mission; raises MissionError on any broken rule."""
    path = Path(path)
    return mission_from_text(read_mission_text(path), path)


def mission_from_text(text: str, path: str | Path) -> Mission:
    """Validate and build a mission from its TOML text (a file's, or one stored in a run's log); `path` names
    it in errors."""
    path = Path(path)
    if text.startswith("\ufeff"):  # a UTF-8 byte-order mark (text stored or read without utf-8-sig)
        text = text[1:]
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg, line, col = _syntax_position(exc, text)
        raise MissionError(path, "", f"TOML syntax error: {msg}" + (f" (column {col})" if col else ""),
                           "fix the TOML syntax at that line (strings need quotes, arrays brackets, "
                           "one key = value per line)", line) from None
    except RecursionError:  # tomllib recurses once per nested array or inline table
        raise MissionError(path, "", "TOML nested too deeply to parse", "no mission value nests more than a few "
                           "arrays or tables deep") from None
    src = Source(str(path), text)
    spec = load_table(MissionSpec, raw, "", src)
    _check_spec(spec, src)
    warnings: list[str] = []
    try:
        with np.errstate(all="raise"):
            world = _build_world(spec, src, warnings)
            system = _build_system(spec, src, warnings)
            mission = Mission(path=path, spec=spec, world=world, system=system, warnings=warnings)
            _check_mission(mission, src)
    except (FloatingPointError, np.linalg.LinAlgError) as exc:
        raise MissionError(path, "", f"the values give a degenerate model ({exc})",
                           "check masses, inertias, sizes and lengths for values far too large or small") from None
    return mission


def _syntax_position(exc: tomllib.TOMLDecodeError, text: str) -> tuple[str, int | None, int | None]:
    """Message, line and column of a TOML error (Python 3.11 keeps them only in the text)."""
    msg = str(exc)
    m = re.search(r"\s*\(at line (\d+), column (\d+)\)", msg)
    if m:
        return msg[: m.start()], int(m.group(1)), int(m.group(2))
    if "(at end of document)" in msg:
        return msg.replace(" (at end of document)", " at the end of the file"), max(1, len(text.splitlines())), None
    return msg, None, None


def _fmt(p: Array) -> str:
    """A point as the user wrote it: [x, y, z] with plain floats."""
    return "[" + ", ".join(f"{float(v):g}" if float(v) != int(v) else f"{float(v):.1f}" for v in p) + "]"


# ------------------------------------------------------------------ builders
QUAT_UNIT_TOLERANCE = 1e-6  # |q| further from 1 than this is normalized with a warning


def _box_rotation(b: BoxSpec, key: str, src: Source, warnings: list[str]) -> Array:
    if b.yaw_deg is not None and b.quat_wxyz is not None:
        raise src.error(key + ".quat_wxyz", "a box takes either yaw_deg or quat_wxyz, not both",
                        "remove one of the two keys")
    if b.quat_wxyz is not None:
        q = np.array(b.quat_wxyz)
        if not np.all(np.isfinite(q)) or np.linalg.norm(q) < 1e-9:
            raise src.error(key + ".quat_wxyz", "quaternion must be non-zero", "e.g. [1, 0, 0, 0] for no rotation")
        if abs(np.linalg.norm(q) - 1.0) > QUAT_UNIT_TOLERANCE:
            warnings.append(f"{src.path}: {key}.quat_wxyz: |q| = {np.linalg.norm(q):.6g}, not 1; it is normalized "
                            "(the box is rotated by q / |q|)")
        return quat_wxyz_to_rot(q)
    if b.yaw_deg is not None:
        return rot_z(np.deg2rad(b.yaw_deg))
    return np.eye(3)


def generate_forest(f: ForestSpec, lower: Array, upper: Array, keep_out_points: list[Array]) -> list[Box]:
    """Cubes of seeded random size, position (and yaw) outside the keep-out spheres.

    Deterministic: numpy's PCG64 seeded with `f.seed`; each candidate draws the same
    numbers in the same order, and a candidate that would enter a keep-out sphere is
    redrawn (at most 200 times per cube, then the cube is skipped; after 20 cubes skipped
    in a row the forest stops, so a keep-out nothing can meet fails in a moment, not minutes).
    """
    rng = np.random.default_rng(f.seed)
    boxes: list[Box] = []
    probe = np.array(keep_out_points, dtype=float).reshape(-1, 3)
    missed = 0
    for _ in range(f.count):
        for _attempt in range(_FOREST_TRIES):
            s = rng.uniform(f.size_min, f.size_max)
            xy = rng.uniform(lower[:2] + s / 2, upper[:2] - s / 2)
            z = lower[2] + s / 2 if f.on_ground else rng.uniform(lower[2] + s / 2, upper[2] - s / 2)
            yaw = rng.uniform(0.0, np.pi / 2) if f.random_yaw else 0.0
            box = Box(center=np.array([xy[0], xy[1], z]), size=np.full(3, s), rotation=rot_z(yaw))
            if probe.size == 0 or box_clearance(probe, box).min() >= f.keep_out:
                boxes.append(box)
                missed = 0
                break
        else:
            missed += 1
            if missed == _FOREST_GIVE_UP:
                break  # no room left outside the keep-out spheres: the rest would miss too
    return boxes


def _build_world(spec: MissionSpec, src: Source, warnings: list[str]) -> World:
    lower, upper = np.array(spec.workspace.lower), np.array(spec.workspace.upper)
    if np.any(upper <= lower):
        raise src.error("workspace.upper", f"must exceed workspace.lower on every axis (lower {_fmt(lower)}, "
                        f"upper {_fmt(upper)})", "swap or fix the corners")
    boxes = []
    for i, b in enumerate(spec.obstacles.box):
        key = f"obstacles.box[{i}]"
        boxes.append(Box(center=np.array(b.center), size=np.array(b.size),
                         rotation=_box_rotation(b, key, src, warnings)))
    f = spec.obstacles.forest
    if f is not None:
        if f.size_min > f.size_max:
            raise src.error("obstacles.forest.size_min", f"must not exceed size_max ({f.size_min} > {f.size_max})",
                            "make size_min <= size_max")
        if np.any(upper - lower < f.size_max):
            raise src.error("obstacles.forest.size_max", "cubes this large do not fit in the workspace",
                            "reduce size_max below the smallest workspace edge")
        keep = [np.array(spec.start), np.array(spec.goal)]
        if spec.tracking.start is not None:
            keep.append(np.array(spec.tracking.start))
        forest = generate_forest(f, lower, upper, keep)
        if f.count and not forest:
            raise src.error("obstacles.forest.keep_out", f"no cube fits: every placement of the first "
                            f"{_FOREST_GIVE_UP} cubes ({_FOREST_TRIES} tries each) came within keep_out = "
                            f"{f.keep_out:g} m of the start, goal or tracking start",
                            "lower keep_out or size_max, or enlarge the workspace")
        if len(forest) < f.count:
            warnings.append(f"{src.path}: obstacles.forest: placed {len(forest)} of {f.count} cubes; the rest did "
                            f"not fit outside the keep-out spheres ({_FOREST_TRIES} tries per cube, and the forest "
                            f"stops after {_FOREST_GIVE_UP} cubes in a row found no place): lower keep_out or count.")
        boxes.extend(forest)
    return World(lower, upper, boxes)


def _check_obstacle_count(spec: MissionSpec, src: Source) -> None:
    f = spec.obstacles.forest
    total = len(spec.obstacles.box) + (f.count if f is not None else 0)
    if total > MAX_OBSTACLES:
        raise src.error("obstacles.forest.count", f"{len(spec.obstacles.box)} boxes plus {f.count if f else 0} "
                        f"forest cubes make {total} obstacles, more than {MAX_OBSTACLES}",
                        f"keep boxes plus forest cubes at most {MAX_OBSTACLES} (the clearance grid holds each)")


def _inertia_matrix(diag: Vec3, products: Vec3) -> Array:
    jxy, jxz, jyz = products
    return np.array([[diag[0], jxy, jxz], [jxy, diag[1], jyz], [jxz, jyz, diag[2]]])


def _check_inertia(j: Array, key: str, src: Source, warnings: list[str], what: str) -> None:
    eig = np.linalg.eigvalsh(j)
    if np.any(eig <= 0.0):
        raise src.error(key, f"inertia of the {what} is not positive definite (eigenvalues "
                        f"{', '.join(f'{e:.4g}' for e in eig)})",
                        "give positive principal moments and products small enough that the matrix stays "
                        "positive definite")
    a, b, c = sorted(eig)
    if c > a + b + 1e-12:
        warnings.append(f"{src.path}: {key}: the {what}'s principal moments break the triangle inequality "
                        f"({c:.4g} > {a:.4g} + {b:.4g}); no real body has them, but the equations of motion "
                        "only need a positive definite inertia, so it is kept.")


def _build_system(spec: MissionSpec, src: Source, warnings: list[str]) -> SystemParams:
    p = spec.system.payload
    j0 = _inertia_matrix(p.inertia, p.inertia_products)
    _check_inertia(j0, "system.payload.inertia", src, warnings, "payload")
    if p.size is not None:
        size = np.array(p.size)
    else:
        try:
            if any(p.inertia_products):
                raise ValueError("principal axes are not the payload axes")
            size = box_size_from_inertia(p.mass, p.inertia)
        except ValueError:
            raise src.error("system.payload.inertia", "no solid box has this inertia, so the payload size cannot "
                            "be derived", "give system.payload.size = [x, y, z] explicitly") from None
    rho = np.array(p.attach_points) if p.attach_points is not None else equilateral_attach_points(size)
    uavs = spec.system.uav
    n = len(uavs)
    if n < 3:
        raise src.error("system.uav", f"needs at least 3 UAVs (got {n}): the allocation needs rank 6",
                        "write three [[system.uav]] tables")
    if len(rho) != n:
        raise src.error("system.payload.attach_points", f"has {len(rho)} points for {n} UAVs",
                        "give one attach point per [[system.uav]] table")
    if len(spec.system.cables.lengths) != n:
        raise src.error("system.cables.lengths", f"has {len(spec.system.cables.lengths)} lengths for {n} UAVs",
                        "give one cable length per [[system.uav]] table")
    # Allocation P = [I ... I; hat(rho_1) ... hat(rho_n)] must have rank 6: collinear points fail.
    sv = np.linalg.svd(rho - rho.mean(axis=0), compute_uv=False)
    if sv[0] == 0.0 or sv[1] / sv[0] < 1e-3:  # relative: independent of the payload's scale
        raise src.error("system.payload.attach_points", "attach points are collinear, so the cables cannot "
                        "produce a moment about that line (allocation rank < 6)",
                        "place the three points on a triangle, e.g. on the payload's top face")
    half = size / 2.0
    if np.any(np.abs(rho) > half + 1e-9):
        warnings.append(f"{src.path}: system.payload.attach_points lie outside the payload box {_fmt(size)}.")
    uav_params = []
    for i, u in enumerate(uavs):
        j = _inertia_matrix(u.inertia, u.inertia_products)
        _check_inertia(j, f"system.uav[{i}].inertia", src, warnings, f"UAV {i + 1}")
        uav_params.append(UavParams(mass=u.mass, inertia=j, max_thrust=u.max_thrust, radius=u.radius,
                                    height=u.height))
    return SystemParams(payload_mass=p.mass, payload_inertia=j0, payload_size=size, attach_points=rho,
                        uavs=tuple(uav_params), cable_lengths=np.array(spec.system.cables.lengths),
                        cable_radius=spec.system.cables.radius)


# ------------------------------------------------------------------ checks
def _blamed(m: Mission, limit: str) -> str:
    """The key a tension-against-hover rule names: the payload's mass when the mission changed it and left this
    limit at its default (the user moved the mass, not the bound), else the limit."""
    mass_changed = m.spec.system.payload.mass != PayloadSpec().mass
    limit_default = getattr(m.spec.limits, limit) == getattr(LimitsSpec(), limit)
    return "system.payload.mass" if mass_changed and limit_default else f"limits.{limit}"


def _check_mission(m: Mission, src: Source) -> None:
    lim = m.spec.limits
    if lim.tension_min >= lim.tension_max:
        raise src.error("limits.tension_min", f"T_l = {lim.tension_min} N must be below T_u = {lim.tension_max} N",
                        "lower tension_min or raise tension_max")
    hover = hover_equilibrium(m.system)
    if not hover.feasible:
        raise src.error("system.payload.attach_points", "with vertical cables some tension would be negative "
                        f"({', '.join(f'{t:.2f}' for t in hover.tensions)} N): the centre of mass is not above "
                        "the attach-point triangle", "move the attach points so their triangle contains the "
                        "centre of mass seen from above")
    if lim.tension_min > hover.tensions.min():
        raise src.error(_blamed(m, "tension_min"), f"T_l = {lim.tension_min} N is above the hover tension of a cable "
                        f"({hover.tensions.min():.2f} N), so the payload could not even hang still",
                        f"lower tension_min below {hover.tensions.min():.2f} N (the paper uses 1 N)")
    worst = float(hover.tensions.max())
    if lim.tension_max < worst:
        raise src.error(_blamed(m, "tension_max"), f"T_u = {lim.tension_max} N is below the hover tension per cable "
                        f"({worst:.2f} N for m0 = {m.system.payload_mass} kg)",
                        f"raise tension_max above {worst:.2f} N or lighten the payload")
    for i, (u, f) in enumerate(zip(m.system.uavs, hover.thrusts)):
        if u.max_thrust < f:
            raise src.error(f"system.uav[{i}].max_thrust", f"{u.max_thrust} N is below the hover need of UAV "
                            f"{i + 1} ({f:.2f} N = m_i g + its cable tension)",
                            f"raise max_thrust above {f:.2f} N (about twice is sensible)")
    _check_faults(m, src)
    _check_cables(m, src)
    r_min = m.r_min
    points = [("start", m.start), ("goal", m.goal)]
    if m.spec.tracking.start is not None:
        points.append(("tracking.start", m.tracking_start))
    for key, p in points:
        if m.world.boundary_clearance(p[None])[0] < 0.0:
            raise src.error(key, f"{_fmt(p)} lies outside the workspace {_fmt(m.world.lower)} .. "
                            f"{_fmt(m.world.upper)}", "move the point inside [workspace]")
        nearest = m.world.nearest_obstacle(p)
        if nearest is not None and nearest.signed_distance <= 0.0:
            raise src.error(key, f"{_fmt(p)} lies inside obstacle {nearest.index} (of {m.world.num_obstacles}, "
                            "forest cubes counted after explicit boxes)",
                            "move the point or the obstacle, or raise obstacles.forest.keep_out")
        c = m.world.clearance_at(p)
        if c < r_min:
            raise src.error(key, f"clearance {c:.3f} m at {_fmt(p)} is below the system radius r_min = "
                            f"{r_min:.3f} m", "move the point away from obstacles and walls by at least "
                            f"{r_min - c:.3f} m, or raise obstacles.forest.keep_out")


def _check_spec(spec: MissionSpec, src: Source) -> None:
    """Rules across keys that need no world or system: checked before either is built (forests take time)."""
    _check_obstacle_count(spec, src)
    if float(np.linalg.norm(np.subtract(spec.goal, spec.start))) < MIN_GOAL_DISTANCE:
        raise src.error("goal", f"{_fmt(np.array(spec.goal))} is the start (closer than {MIN_GOAL_DISTANCE} m): "
                        "there is nothing to plan", "move the goal away from the start")
    sm = spec.smoother
    if sm.poly_degree < 2 * sm.derivative_order - 1:
        raise src.error("smoother.poly_degree", f"n = {sm.poly_degree} is below 2 r - 1 = "
                        f"{2 * sm.derivative_order - 1} (r = smoother.derivative_order = {sm.derivative_order})",
                        f"raise poly_degree to at least {2 * sm.derivative_order - 1} or lower derivative_order")
    _check_rates(spec, src)
    _check_flight_size(spec, src)


NEST_TOLERANCE = 1e-9  # a whole number of short periods may miss the long one by this fraction of it


def whole_ratio(long: float, short: float) -> int | None:
    """long / short as a positive integer, None when the periods do not nest: the loader's rule, and the SITL
    plant's and bridge's when they count physics steps and ticks."""
    k = int(round(long / short))
    return k if k >= 1 and abs(k * short - long) <= NEST_TOLERANCE * long else None


def _check_rates(spec: MissionSpec, src: Source) -> None:
    """Physics step | attitude period | controller period | telemetry periods, each a whole multiple."""
    sim, ctl, rt = spec.simulation, spec.controller, spec.runtime
    k_att = whole_ratio(1.0 / sim.attitude_rate_hz, sim.physics_dt)
    if k_att is None:
        raise src.error("simulation.attitude_rate_hz", f"the attitude period 1/{sim.attitude_rate_hz:g} s is not "
                        f"a whole number of physics steps (physics_dt = {sim.physics_dt:g} s)",
                        "make 1 / attitude_rate_hz a multiple of simulation.physics_dt, e.g. 500 Hz with 0.001 s")
    if whole_ratio(1.0 / ctl.rate_hz, k_att * sim.physics_dt) is None:
        raise src.error("controller.rate_hz", f"the controller period 1/{ctl.rate_hz:g} s is not a whole number "
                        f"of attitude periods (simulation.attitude_rate_hz = {sim.attitude_rate_hz:g})",
                        "make attitude_rate_hz a multiple of controller.rate_hz, e.g. 100 Hz with 500 Hz")
    for key, rate in (("runtime.gcs_rate_hz", rt.gcs_rate_hz), ("runtime.telemetry_rate_hz", rt.telemetry_rate_hz)):
        if rate is not None and whole_ratio(1.0 / rate, 1.0 / ctl.rate_hz) is None:
            raise src.error(key, f"{rate:g} Hz does not divide the controller rate {ctl.rate_hz:g} Hz",
                            "give a rate that divides controller.rate_hz, e.g. 10 Hz with 100 Hz")


def straight_line_time(distance: float, v_max: float, a_max: float) -> float:
    """Rest-to-rest time over `distance` at the limits: a trapezoid, or a triangle when the two ramps
    (v_max^2 / a_max together) do not fit."""
    if distance >= v_max**2 / a_max:
        return distance / v_max + v_max / a_max
    return 2.0 * float(np.sqrt(distance / a_max))


def _check_flight_size(spec: MissionSpec, src: Source) -> None:
    """A lower bound on the flight time, and the reference, simulation and Stage II sizes it implies."""
    lim, sm, sim = spec.limits, spec.smoother, spec.simulation
    d = float(np.linalg.norm(np.subtract(spec.goal, spec.start)))
    t_ref = straight_line_time(d, lim.v_max, lim.a_max) * sm.time_scale  # every path takes at least this
    t_flight = t_ref + sim.settle_time_s
    what = (f"the straight line from start to goal ({d:.4g} m) at v_max = {lim.v_max:g} m/s, a_max = "
            f"{lim.a_max:g} m/s^2 takes at least {t_ref:.4g} s")
    if t_flight > MAX_FLIGHT_S:
        raise src.error("limits.v_max", f"{what}, {t_flight:.4g} s with the settle time: more than the "
                        f"{MAX_FLIGHT_S:g} s a mission may fly", "raise v_max or a_max, lower smoother.time_scale "
                        "or simulation.settle_time_s, or bring the goal closer")
    samples = t_ref * sm.output_rate_hz
    if samples > MAX_REFERENCE_SAMPLES:
        raise src.error("smoother.output_rate_hz", f"{what}: at {sm.output_rate_hz:g} Hz the reference has at "
                        f"least {samples:.3g} samples, more than {MAX_REFERENCE_SAMPLES:g}",
                        "lower output_rate_hz (the controller rate is enough) or shorten the flight")
    steps = t_flight / sim.physics_dt
    if steps > MAX_PHYSICS_STEPS:
        raise src.error("simulation.physics_dt", f"{what}: with the settle time that is at least {steps:.3g} "
                        f"physics steps of {sim.physics_dt:g} s, more than {MAX_PHYSICS_STEPS:g}",
                        "raise physics_dt (0.001 s is the measured choice) or shorten the flight")
    n_samples = max(t_ref / sm.sample_interval_s, d / sm.sample_spacing)
    if n_samples > MAX_SMOOTHER_SAMPLES:
        key = "smoother.sample_spacing" if d / sm.sample_spacing >= t_ref / sm.sample_interval_s \
            else "smoother.sample_interval_s"
        raise src.error(key, f"Stage II would need at least {n_samples:.3g} samples along the {d:.4g} m from "
                        f"start to goal ({t_ref:.4g} s), more than {MAX_SMOOTHER_SAMPLES}",
                        "raise smoother.sample_spacing or sample_interval_s, or bring the goal closer")


def _check_cables(m: Mission, src: Source) -> None:
    """Each UAV, hovering on its vertical cable above its attach point, lies outside the payload box."""
    half = m.system.payload_size / 2.0
    for i, (rho, l_i, uav) in enumerate(zip(m.system.attach_points, m.system.cable_lengths, m.system.uavs)):
        b = uav.bounding_radius
        e2 = float(np.sum(np.maximum(np.abs(rho[:2]) - half[:2], 0.0) ** 2))  # attach point beside the box
        if e2 >= b * b:
            continue
        need = float(half[2] - rho[2] + np.sqrt(b * b - e2))  # the UAV's bounding sphere clears the top face
        if l_i < need:
            raise src.error("system.cables.lengths", f"cable {i + 1} is {l_i:g} m, shorter than the {need:.3f} m "
                            f"that puts UAV {i + 1} (bounding radius {b:.3f} m) outside the payload box "
                            f"{_fmt(m.system.payload_size)} when it hovers above its attach point",
                            f"make every cable at least {need:.3f} m long, or attach it higher")


def _check_faults(m: Mission, src: Source) -> None:
    """[faults]: vehicles that exist, windows that end after they begin, for_s only for a freeze."""
    n = m.system.n
    for i, f in enumerate(m.spec.faults.link):
        key = f"faults.link[{i}]"
        if f.vehicle > n:
            raise src.error(f"{key}.vehicle", f"vehicle {f.vehicle} does not exist (the system has {n} UAVs)",
                            f"give a system id 1..{n}, or 0 for every vehicle")
        if f.end_s is not None and f.end_s <= f.start_s:
            raise src.error(f"{key}.end_s", f"the window ends at {f.end_s} s, not after it begins at {f.start_s} s",
                            "make end_s larger than start_s, or leave it out for a fault that never ends")
    for i, f in enumerate(m.spec.faults.process):
        if f.for_s is not None and f.action != "freeze":
            raise src.error(f"faults.process[{i}].for_s", f"only a freeze lasts a while (action is {f.action!r})",
                            "remove for_s, or set action = \"freeze\"")
    for i, f in enumerate(m.spec.faults.ground_link):
        if f.end_s <= f.start_s:
            raise src.error(f"faults.ground_link[{i}].end_s", f"the window ends at {f.end_s} s, not after it "
                            f"begins at {f.start_s} s", "make end_s larger than start_s")


__all__ = ["Mission", "MissionError", "MissionSpec", "load_mission", "generate_forest", "GRAVITY"]
