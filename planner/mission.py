"""Mission files: YAML → validated :class:`Mission`.

A mission file names a terrain, a robot, guidance/bounce/planner settings and
a list of waypoints. :func:`load_mission` reads one, validates every field and returns frozen
dataclasses in SI units and radians (degrees exist only in the YAML). Anything wrong raises
:class:`hopmission.planner.errors.MissionError` with ONE line::

    <file>:<line>: <field>: <what is wrong, with the offending value and what is allowed>

e.g. ``missions/x.yaml:14: waypoints[2].impact_angle_deg: must be a number in [-90, 0),
got 'steep'``. Field paths use dots and ``[i]``; YAML syntax errors read
``<file>:<line>: YAML syntax error: <problem>``.

How the file is read
--------------------
* Safe loading only: the document is *composed* (``yaml.SafeLoader``) into a node graph and
  validated from the nodes, so every value keeps its line; only plain scalars (str, int,
  float, bool, null) are ever constructed. Explicit tags other than the standard ones, and
  merge keys (``<<``), are refused.
* Bounded: at most :data:`MAX_BYTES` bytes, :data:`MAX_DEPTH` levels of nesting, and aliases
  may not expand the document beyond :data:`MAX_NODES` nodes ("billion laughs"); recursive
  aliases are refused. Exactly one YAML document.
* Booleans are not numbers, NaN and infinities are refused, an explicit ``null`` means "not
  given" (the default applies). Unquoted exponent floats without a dot (``1e3``, which YAML 1.1
  reads as a string) are accepted as numbers. Duplicate keys are errors.
* Relative file paths (heightmaps, restitution grids) resolve against the mission file's
  folder.
* The mapping sections (``robot``, ``guidance``, ``bounce``, ``planner``, ``expect``,
  ``dispersions``, ``navigation``) are tables, :data:`SECTIONS`: each key with its reader (type,
  range, choices) and the dataclass field it sets.

Variants
--------
``variants:`` (an extension of the mission format) is a list of ``{label: ..., <overrides>}``.
Each variant is the base mission deep-merged with its overrides -- mappings merge key by
key, lists and scalars replace, and ``terrain`` is replaced as a whole when the override
gives ``type`` -- and is validated like a full mission; its errors name
``variants[i].<field>``. The paper's cases are single missions whose variants are the curves
of one figure.
"""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, make_dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, NoReturn

import numpy as np
import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from hopmission.guidance.flight import TIME_TO_GO_MODES
from hopmission.guidance.navigation.settings import (
    AltimeterModel,
    BeaconModel,
    ImuModel,
    NavSettings,
    ThrusterModel,
)

from .body import SHAPES as BODY_SHAPES
from .body import Body
from .bounce import MODELS as BOUNCE_MODELS
from .bounce import BounceSettings
from .contact import TANGENTIAL_RESTITUTION
from .errors import FieldError, MissionError
from .expect import THRESHOLDS
from .terrain import Terrain
from .terrain.loaders import MAX_GRID_ELEMENTS
from .terrain.raster import (
    decimated,
    grid_span,
    is_raster,
    open_header,
    read_resampled,
    read_window,
)

__all__ = [
    "BOUNCE_MODEL_CHOICES",
    "BounceConfig",
    "Dispersion",
    "Dispersions",
    "CELL_SIZE_RANGE",
    "EARTH_FRACTION_RANGE",
    "EARTH_GRAVITY",
    "GRAVITY_RANGE",
    "Expect",
    "GuidanceConfig",
    "MAX_ACCEL",
    "MAX_BYTES",
    "MAX_COORD",
    "MAX_DEPTH",
    "MAX_NODES",
    "MAX_SPEED",
    "Mission",
    "PlannerConfig",
    "RobotConfig",
    "SECTIONS",
    "TIME_TO_GO_CHOICES",
    "Variant",
    "Waypoint",
    "Z_SCALE_RANGE",
    "load_mission",
    "parse_mission",
]

#: Largest mission file accepted (bytes).
MAX_BYTES = 1 << 20
#: Largest number of YAML nodes after alias expansion.
MAX_NODES = 100_000
#: Deepest nesting of YAML collections.
MAX_DEPTH = 64
#: g_e of the paper, section 5 (m/s²); ``gravity: {earth_fraction: f}`` means ``f * 9.8``.
EARTH_GRAVITY = 9.8
#: A waypoint's explicit z must match the terrain height to this (m).
Z_TOLERANCE = 1e-3
#: Range of ``gravity`` (m/s²): small bodies (1e-3) to super-Earths (100).
GRAVITY_RANGE = (1e-3, 100.0)
#: Range of ``gravity.earth_fraction`` (the same span in units of :data:`EARTH_GRAVITY`).
EARTH_FRACTION_RANGE = (1e-4, 10.0)
#: Largest |coordinate| of any position, station, height or width in a mission (m).
MAX_COORD = 1e6
#: Largest speed in a mission (m/s): launch speeds, the speed limit, the stop speed.
MAX_SPEED = 1e3
#: Largest lateral acceleration of the thruster (m/s²).
MAX_ACCEL = 1e3
#: Range of a heightmap's ``cell_size`` (m).
CELL_SIZE_RANGE = (1e-3, 1e4)
#: Range of a heightmap's ``z_scale``.
Z_SCALE_RANGE = (1e-6, 1e3)

_COORD = {"lo": -MAX_COORD, "hi": MAX_COORD}

_DEG = math.pi / 180.0


# --------------------------------------------------------------------------------------------
# The Mission object
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Dispersion:
    """Launch dispersion, sampled by the planner with the mission/CLI seed.

    Attributes
    ----------
    angle : float
        σ of the launch elevation error (rad), >= 0.
    heading : float
        σ of the launch heading error (rad), >= 0.
    speed : float
        Relative σ of the launch speed (dimensionless), in [0, 0.5).
    """

    angle: float = 0.0
    heading: float = 0.0
    speed: float = 0.0


@dataclass(frozen=True)
class Dispersions:
    """Standard deviations of a dispersion campaign (``dispersions:``), all >= 0.

    Each run of ``hopmission montecarlo`` draws, from its own seed, a start-position error
    for the first hop and, for every hop, independent normal errors with these standard
    deviations (see :mod:`hopmission.planner.campaign`).

    Attributes
    ----------
    launch_angle : float
        σ of the launch elevation error (rad).
    launch_heading : float
        σ of the launch heading error (rad).
    launch_speed : float
        σ of the launch speed error (m/s).
    restitution : float
        σ of the restitution error added to every patch of the hop's bounce chain
        (dimensionless; the result is clipped to [0, 1]).
    start_position : float
        σ of each horizontal coordinate of the first hop's start (m).
    thrust_scale : float
        σ of the thruster's delivered/commanded ratio (fraction; 0.05 = 5 %).
    terrain_height : float
        σ of the elevation map's error (m): the true ground around each hop's landing is the
        map raised by one draw of it (see :mod:`hopmission.planner.campaign`).
    friction : float
        σ of the ground's friction coefficient, per hop (the result is kept >= 0; the
        ``impulse`` bounce model).
    """

    launch_angle: float = 0.0
    launch_heading: float = 0.0
    launch_speed: float = 0.0
    restitution: float = 0.0
    start_position: float = 0.0
    thrust_scale: float = 0.0
    terrain_height: float = 0.0
    friction: float = 0.0

    @property
    def zero(self):
        """All standard deviations are zero."""
        return not any((self.launch_angle, self.launch_heading, self.launch_speed,
                        self.restitution, self.start_position, self.thrust_scale,
                        self.terrain_height, self.friction))


@dataclass(frozen=True)
class RobotConfig:
    """The robot and its launch.

    Attributes
    ----------
    launch_angle : float
        Launch flight-path angle γ_i (rad), in (0, 90°).
    launch_speed : {"ballistic", "seed"} or float
        ``"ballistic"``: the exact speed of the unguided arc through the aim point;
        ``"seed"``: the paper's section-5 formula; or a fixed speed (m/s), > 0.
    max_lateral_accel : float or None
        Saturation of the thruster's lateral acceleration (m/s²), > 0.
    thruster_elevation : tuple of float or None
        Cable-actuation range (θ_min, θ_max) of the thruster elevation (rad), section 4.1.
    max_launch_speed : float or None
        Hops needing a faster launch are routed via intermediate sites (m/s), > 0.
    launch_dispersion : Dispersion or None
        Launch errors that :func:`hopmission.planner.run.run_mission` samples (re-planning
        every hop from where it settled), or None for a perfect launch. Python only: a
        mission file gives its errors in ``dispersions:`` (the ``robot.launch_dispersion`` key
        is refused, naming it).
    shape : {"sphere", "box"}
        The contact body of the ``impulse`` and ``mujoco`` bounce models: a sphere, or a cube
        (MuJoCo only; the impulse model treats every body as round).
    radius : float
        Sphere radius or half the cube's side (m), > 0.
    inertia : {"solid", "locked"} or float
        Moment of inertia about the centre over ``m r²``: ``"solid"`` (2/5 for a sphere, 2/3
        for a cube), ``"locked"`` (the body slides but does not rotate), or a number > 0.
    """

    launch_angle: float = 50.0 * _DEG
    launch_speed: str | float = "ballistic"
    max_lateral_accel: float | None = None
    thruster_elevation: tuple[float, float] | None = None
    max_launch_speed: float | None = None
    launch_dispersion: Dispersion | None = None
    shape: str = "sphere"
    radius: float = 0.1
    inertia: str | float = "solid"

    @property
    def body(self) -> Body:
        """The contact body (:class:`~hopmission.planner.body.Body`) of ``shape``, ``radius``
        and ``inertia``."""
        k = self.inertia
        k = None if k == "locked" else (BODY_SHAPES[self.shape] if k == "solid" else k)
        return Body(self.shape, self.radius, k)


@dataclass(frozen=True)
class GuidanceConfig:
    """GENEX settings.

    Attributes
    ----------
    order : int
        Order n >= 0 of the GENEX cost (section 3), at most 6.
    time_to_go : {"planned", "min_effort", "range"}
        Time-to-go estimator (see :mod:`hopmission.guidance.time_to_go`).
    """

    order: int = 0
    time_to_go: str = "planned"


@dataclass(frozen=True)
class BounceConfig:
    """After-landing bounce chain.

    Attributes
    ----------
    model : {"specular", "seed", "impulse", "mujoco"}
        ``"specular"``: reflect about the patch normal, speed × μ; ``"seed"``: the paper's
        section 2.1 rule (equal on flat ground); ``"impulse"``: rigid-body impacts with
        Coulomb friction and spin, then a roll-out to rest (:mod:`hopmission.planner.contact`);
        ``"mujoco"``: the MuJoCo contact engine (the ``mujoco`` extra).
    stop_speed : float
        The robot settles when an impact leaves it slower than this (m/s), > 0.
    max_bounces : int
        Cap on the number of bounces, 0 to 1000 in a mission file.
    friction : float
        Coulomb friction coefficient of the ground (``impulse``, ``mujoco``), >= 0.
    rolling_resistance : float
        Rolling-resistance torque over ``radius × normal force`` (``impulse``, ``mujoco``),
        >= 0.
    tangential_restitution : float
        ``impulse``: the slip after a sticking impact over the slip before, negated, in
        [-1, 1] (0 a rigid stick; the default is fitted to MuJoCo).
    """

    model: str = "specular"
    stop_speed: float = 1.0
    max_bounces: int = 50
    friction: float = 0.5
    rolling_resistance: float = 0.2
    tangential_restitution: float = TANGENTIAL_RESTITUTION


@dataclass(frozen=True)
class PlannerConfig:
    """Choice of impact angle, aim point and routing.

    Attributes
    ----------
    impact_angle : "auto" or float
        ``"auto"`` (chosen per hop from predicted drift) or a fixed γ_f (rad) in [-90°, 0).
    impact_angle_range : tuple of float
        Range (lo, hi) searched by ``auto`` (rad), -90° <= lo < hi < 0.
    candidates : int
        Number of evenly spaced γ_f over ``impact_angle_range`` whose planned effort is the
        recording's effort curve (with ``auto``), >= 2. It does not set the angles ``auto``
        scans; only without an unguided arc (a fixed launch speed) it centres the tie-break
        between angles of equal drift on the cheapest of them.
    aim : {"waypoint", "compensate"}
        Aim at the waypoint, or aim so that the settle point is the waypoint.
    max_landing_slope : float
        Patches steeper than this are not landing sites (rad), in (0, 90°).
    routing : {"auto", "off"}
        Route around hops that cannot be flown directly, or not.
    objective : {"nominal", "robust"} or None
        What the pinpoint search (``aim: compensate``) minimises: the nominal predicted final
        error, or its ``risk_quantile`` over the mission's ``dispersions``. None (the file
        does not say): ``robust`` when the mission has dispersions, else ``nominal``.
    risk_quantile : float
        The quantile robust mode minimises, in (0, 1).
    approach : {"direct", "auto"}
        Fly straight to every waypoint, or (robust mode) reach a waypoint whose direct hop
        would settle widely through a via site a short hop away, on the side its patch falls
        toward (:mod:`hopmission.planner.approach`).
    tolerance : float or None
        A waypoint is reached when the robot rests within this distance of it (m), > 0; a plan
        that does not rest there says so (:mod:`hopmission.planner.reach`). None: the
        mission's ``expect: max_final_error``, else :data:`hopmission.planner.reach.TOLERANCE`
        with ``aim: compensate`` (with ``aim: waypoint``, no rest point is asked for).
    replan : bool
        Re-decide every hop from where the robot believes it rests, in every campaign run
        (:mod:`hopmission.planner.policy`); ``plan`` always decides from there. Default False:
        every campaign run flies the nominal plan's aims.
    max_corrections : int
        Extra hops toward a waypoint the robot rests farther than ``tolerance`` from, per
        waypoint, >= 0 (default 0); a correction is a hop of its own kind (``correction``).
    """

    impact_angle: str | float = "auto"
    impact_angle_range: tuple[float, float] = (-90.0 * _DEG, -20.0 * _DEG)
    candidates: int = 15
    aim: str = "waypoint"
    max_landing_slope: float = 35.0 * _DEG
    routing: str = "auto"
    objective: str | None = None
    risk_quantile: float = 0.95
    approach: str = "direct"
    tolerance: float | None = None
    replan: bool = False
    max_corrections: int = 0


@dataclass(frozen=True, eq=False)
class Waypoint:
    """A waypoint on the terrain.

    Attributes
    ----------
    position : ndarray, shape (3,)
        Position (m); z is the terrain height when the file omits it. Read-only.
    impact_angle : float or None
        Impact angle (rad) of the hop that ARRIVES here, overriding the planner.
    label : str or None
        Free text.
    line : int
        Line of the waypoint in the YAML file.
    """

    position: np.ndarray
    impact_angle: float | None = None
    label: str | None = None
    line: int = 0


Expect = make_dataclass(
    "Expect",
    [(t.key, (int if t.integer else float) | None, field(default=None)) for t in THRESHOLDS],
    frozen=True,
)
Expect.__module__ = __name__
Expect.__doc__ = """Report thresholds checked on a planned mission (all optional, >= 0).

One field per row of :data:`hopmission.planner.expect.THRESHOLDS`, each ``None`` when not
given; every hop is checked.

Attributes
----------
""" + "".join(
    f"{t.key} : {'int' if t.integer else 'float'} or None\n"
    f"    Largest {'|' + t.column + '|' if t.absolute else t.column} ({t.unit}).\n"
    for t in THRESHOLDS
)


@dataclass(frozen=True)
class Variant:
    """One labelled variant of a mission (e.g. one curve of a paper figure)."""

    label: str
    mission: Mission


@dataclass(frozen=True, eq=False)
class Mission:
    """A validated mission.

    Attributes
    ----------
    name : str
        ``[A-Za-z0-9._-]+``, used in output file names.
    gravity : float
        Gravitational acceleration (m/s²), > 0.
    terrain : hopmission.planner.terrain.Terrain
        The ground.
    terrain_spec : dict
        The validated ``terrain`` mapping with defaults filled in and file paths resolved
        (YAML units), for the recording.
    robot, guidance, bounce, planner
        Settings, see the classes.
    waypoints : tuple of Waypoint
        At least two; the first is the start.
    expect : Expect or None
        Report thresholds.
    description : str or None
    seed : int or None
        Random seed (launch dispersion; the campaign seed of ``hopmission montecarlo``), >= 0.
    dispersions : Dispersions or None
        The dispersion campaign's standard deviations (``dispersions:``), None when absent.
    navigation : hopmission.guidance.navigation.NavSettings or None
        Sensors, thruster realisation and prior of a navigated mission (``navigation:``);
        None: the hops are flown on the true state.
    variants : tuple of Variant
        Empty when none. A variant's own ``variants`` is empty.
    source : pathlib.Path or None
        The mission file, None for :func:`parse_mission` text.
    source_sha256 : str
        Hex SHA-256 of the file bytes (UTF-8 of the text for :func:`parse_mission`).
    line_of : Mapping[str, int]
        Field path (as in error messages, without the variant prefix) → YAML line. The base
        mission also maps every ``variants[i].<field>``.
    source_name : str
        The file name as used in error messages.
    field_prefix : str
        ``""``, or ``"variants[i]."`` for a variant's mission.
    """

    name: str
    gravity: float
    terrain: Terrain
    terrain_spec: dict
    robot: RobotConfig
    guidance: GuidanceConfig
    bounce: BounceConfig
    planner: PlannerConfig
    waypoints: tuple[Waypoint, ...]
    expect: Expect | None = None
    description: str | None = None
    seed: int | None = None
    dispersions: Dispersions | None = None
    navigation: NavSettings | None = None
    variants: tuple[Variant, ...] = ()
    source: Path | None = None
    source_sha256: str = field(default="", repr=False)
    line_of: Mapping[str, int] = field(default_factory=lambda: MappingProxyType({}), repr=False)
    source_name: str = "<string>"
    field_prefix: str = ""

    @cached_property
    def bounce_settings(self) -> BounceSettings:
        """The settle chain's settings: ``bounce`` with the robot's contact body
        (:class:`~hopmission.planner.bounce.BounceSettings`, validated once per mission)."""
        return BounceSettings.of(self.bounce, body=self.robot.body)

    def where(self, path: str) -> str:
        """``"<file>:<line>: <prefix><path>"`` for an error about field ``path``.

        ``path`` is looked up in :attr:`line_of`; when it is not there, its longest known
        parent is used (``"waypoints[3].at"`` → ``"waypoints[3]"``), else line 1.

        Parameters
        ----------
        path : str
            Field path, e.g. ``"waypoints[3]"``.
        """
        return (
            f"{self.source_name}:{_lookup_line(self.line_of, path, 1)}: {self.field_prefix}{path}"
        )


# --------------------------------------------------------------------------------------------
# Public entry points
# --------------------------------------------------------------------------------------------


def load_mission(path) -> Mission:
    """Read and validate a mission file.

    Parameters
    ----------
    path : str or os.PathLike
        The YAML file. Relative paths inside it resolve against its folder.

    Returns
    -------
    Mission

    Raises
    ------
    MissionError
        One line naming the file, the line and the field.
    """
    path = Path(path)
    name = str(path)
    import os
    import stat

    try:  # non-blocking open, so that a FIFO or device is refused instead of waited on
        with open(os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0)), "rb") as f:
            mode = os.fstat(f.fileno()).st_mode
            if not stat.S_ISREG(mode):
                raise OSError(0, "Is a directory" if stat.S_ISDIR(mode) else "not a regular file")
            data = f.read(MAX_BYTES + 1)
    except OSError as exc:
        reason = exc.strerror or type(exc).__name__
        raise MissionError(_one_line(f"{name}: cannot read the mission file: {reason}")) from None
    if len(data) > MAX_BYTES:
        raise MissionError(
            f"{name}: the mission file is larger than {MAX_BYTES} bytes (1 MiB), the limit"
        )
    text = _decode(data, name, "the mission file is not UTF-8 text")
    return _parse(text, name, path.resolve().parent, path, hashlib.sha256(data).hexdigest())


def _decode(data: bytes, name: str, what: str) -> str:
    """UTF-8 text of a mission, or a one-line MissionError with the line of the bad byte."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise MissionError(f"{name}:{line}: {what} (byte {exc.start})") from None


def parse_mission(text: str, source: str = "<string>", base_dir=None) -> Mission:
    """Validate a mission given as YAML text (for tests and tools).

    Parameters
    ----------
    text : str
        The YAML document.
    source : str
        Name used in error messages.
    base_dir : str or os.PathLike, optional
        Folder that relative file paths resolve against (default: the current folder).

    Returns
    -------
    Mission
    """
    if isinstance(text, bytes):
        data = text
        text = _decode(data, source, "the mission text is not UTF-8")
    else:
        data = text.encode("utf-8")
    if len(data) > MAX_BYTES:
        raise MissionError(
            f"{source}: the mission text is larger than {MAX_BYTES} bytes (1 MiB), the limit"
        )
    base = Path(base_dir) if base_dir is not None else Path.cwd()
    return _parse(text, source, base.resolve(), None, hashlib.sha256(data).hexdigest())


# --------------------------------------------------------------------------------------------
# YAML → node graph, with limits
# --------------------------------------------------------------------------------------------

_T = "tag:yaml.org,2002:"
_STR, _INT, _FLOAT, _BOOL, _NULL = (_T + t for t in ("str", "int", "float", "bool", "null"))
_SEQ, _MAP, _MERGE = _T + "seq", _T + "map", _T + "merge"
_PLAIN_TAGS = {_STR, _INT, _FLOAT, _BOOL, _NULL}
# YAML 1.1 reads 1e3 (no dot) as a string; accept it as a float when unquoted.
_EXP_FLOAT = re.compile(r"[-+]?(?:\d[\d_]*\.?[\d_]*|\.\d[\d_]*)[eE][-+]?\d+")


class _TooDeep(Exception):
    def __init__(self, line):
        self.line = line


_TEXT_TAGS = (_T + "timestamp", _T + "value", _MERGE)


class _Loader(yaml.SafeLoader):
    """SafeLoader that bounds the nesting depth while composing (the composer recurses).

    Plain scalars that YAML 1.1 would read as dates (``2024-05-01``), as the ``=`` value key
    or as the merge key ``<<`` are text here: a date in ``description:`` is free text,
    elsewhere it is "not a number"; a plain ``<<`` key is refused by :func:`_mapping`.
    """

    yaml_implicit_resolvers = {
        first: [(tag, rx) for tag, rx in resolvers if tag not in _TEXT_TAGS]
        for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
    }

    def __init__(self, stream):
        super().__init__(stream)
        self._depth = 0

    def compose_node(self, parent, index):
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _TooDeep(self.peek_event().start_mark.line + 1)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def _compose(text: str, source: str) -> Node | None:
    loader = None
    try:
        loader = _Loader(text)  # the reader checks for unprintable characters here
        return loader.get_single_node()
    except _TooDeep as exc:
        raise MissionError(
            f"{source}:{exc.line}: YAML nesting deeper than {MAX_DEPTH} levels"
        ) from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else 1
        problem = exc.problem or "invalid YAML"
        if isinstance(exc, yaml.composer.ComposerError) and "single document" in (
            exc.context or ""
        ):
            raise MissionError(
                f"{source}:{line}: more than one YAML document; a mission file holds exactly one"
            ) from None
        if exc.context:
            at = f" at line {exc.context_mark.line + 1}" if exc.context_mark else ""
            problem = f"{problem} ({exc.context}{at})"
        raise MissionError(_one_line(f"{source}:{line}: YAML syntax error: {problem}")) from None
    except yaml.reader.ReaderError as exc:
        line = text.count("\n", 0, max(exc.position, 0)) + 1
        char = f" (character #x{exc.character:04x})" if isinstance(exc.character, int) else ""
        raise MissionError(
            _one_line(f"{source}:{line}: YAML syntax error: {exc.reason}{char}")
        ) from None
    except yaml.YAMLError as exc:
        raise MissionError(_one_line(f"{source}:1: YAML syntax error: {exc}")) from None
    except RecursionError:
        raise MissionError(f"{source}:1: YAML nesting too deep") from None
    finally:
        if loader is not None:
            loader.dispose()


def _check_expansion(root: Node, source: str) -> None:
    """Refuse recursive aliases and documents expanding beyond MAX_NODES nodes.

    Counts the nodes of the tree that aliases expand to, without expanding it: each distinct
    node's expanded size is computed once (iterative post-order, memoized by identity).
    """
    size: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[Node, bool]] = [(root, False)]
    while stack:
        node, done = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            total = 1 + sum(size[id(c)] for c in _children(node))
            size[key] = min(total, MAX_NODES + 1)
            continue
        if key in size:
            continue
        if key in on_path:
            raise MissionError(
                f"{source}:{node.start_mark.line + 1}: a YAML alias refers to a collection "
                f"that contains it (recursive structure)"
            )
        on_path.add(key)
        stack.append((node, True))
        for child in _children(node):
            if id(child) in on_path:
                raise MissionError(
                    f"{source}:{child.start_mark.line + 1}: a YAML alias refers to a "
                    f"collection that contains it (recursive structure)"
                )
            if id(child) not in size:
                stack.append((child, False))
    if size[id(root)] > MAX_NODES:
        line = 1
        if isinstance(root, MappingNode):
            for k, v in root.value:
                if size[id(v)] > MAX_NODES:
                    line = k.start_mark.line + 1
                    break
        raise MissionError(
            f"{source}:{line}: YAML aliases expand the document to more than {MAX_NODES} "
            f"nodes, the limit (write the values out instead)"
        )


def _check_tags(root: Node, source: str) -> None:
    """Refuse explicit tags other than the plain ones (``!!python/...``, ``!custom``, ...).

    Walks the expanded tree iteratively (its size is bounded by :func:`_check_expansion`),
    so the error can name the field.
    """
    stack: list[tuple[Node, str]] = [(root, "")]
    while stack:
        node, path = stack.pop()
        ok = (
            _PLAIN_TAGS
            if isinstance(node, ScalarNode)
            else ({_SEQ} if isinstance(node, SequenceNode) else {_MAP})
        )
        if node.tag not in ok and node.tag != _MERGE:
            tag = node.tag.replace(_T, "!!")
            where = f"{path}: " if path else ""
            raise MissionError(
                _one_line(
                    f"{source}:{_line(node)}: {where}unsupported YAML tag {tag!r}; "
                    f"mission files hold plain values only"
                )
            )
        if isinstance(node, SequenceNode):
            stack.extend((item, f"{path}[{i}]") for i, item in enumerate(node.value))
        elif isinstance(node, MappingNode):
            for k, v in node.value:
                name = k.value if isinstance(k, ScalarNode) else "?"
                stack.append((k, path or "(key)"))
                stack.append((v, f"{path}.{name}" if path else name))


def _children(node: Node):
    if isinstance(node, SequenceNode):
        return node.value
    if isinstance(node, MappingNode):
        return [n for pair in node.value for n in pair]
    return ()


# --------------------------------------------------------------------------------------------
# Validation context and small helpers
# --------------------------------------------------------------------------------------------


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def _line(node: Node) -> int:
    return node.start_mark.line + 1


def _lookup_line(line_of: Mapping[str, int], path: str, default: int) -> int:
    """Line of ``path`` or of its longest known parent."""
    while path:
        if path in line_of:
            return line_of[path]
        cut = max(path.rfind("."), path.rfind("["))
        if cut <= 0:
            break
        path = path[:cut]
    return line_of.get(path, default)


def _fmt(x: float) -> str:
    """Compact number for messages: -90, 0.5, 1e-06."""
    return format(float(x), "g")


class _Ctx:
    """Where errors go: the source name, a field prefix and the path → line map."""

    def __init__(self, source: str, base_dir: Path, prefix: str = ""):
        self.source = source
        self.base_dir = base_dir
        self.prefix = prefix
        self.line_of: dict[str, int] = {}

    def fail(self, path: str, line: int, message: str) -> NoReturn:
        field = f"{self.prefix}{path}".rstrip(".")
        head = f"{field}: " if field else ""
        raise MissionError(_one_line(f"{self.source}:{line}: {head}{message}"))

    def note(self, path: str, line: int) -> None:
        self.line_of[path] = line


_CONSTRUCTOR = SafeConstructor()


def _scalar(node: ScalarNode) -> Any:
    """Python value of a plain scalar node (str, int, float, bool, None)."""
    tag = node.tag
    if tag == _STR:
        if node.style is None and _EXP_FLOAT.fullmatch(node.value):
            return float(node.value.replace("_", ""))
        return node.value
    if tag == _INT:
        return _CONSTRUCTOR.construct_yaml_int(node)
    if tag == _FLOAT:
        return _CONSTRUCTOR.construct_yaml_float(node)
    if tag == _BOOL:
        return _CONSTRUCTOR.construct_yaml_bool(node)
    if tag == _NULL:
        return None
    raise TypeError(tag)


def _describe(node: Node) -> str:
    """The offending value, as written, for messages."""
    if isinstance(node, ScalarNode):
        text = node.value if len(node.value) <= 60 else node.value[:57] + "..."
        if node.tag == _BOOL:
            return f"{text} (a boolean)"
        if node.tag == _NULL:
            return "null"
        if node.tag in (_INT, _FLOAT) or (
            node.tag == _STR and node.style is None and _EXP_FLOAT.fullmatch(node.value)
        ):
            return text
        if node.tag == _STR:
            return repr(text)
        return f"{text!r} (tagged {node.tag})"
    if isinstance(node, SequenceNode):
        n = len(node.value)
        return f"a list of {n} item{'s' if n != 1 else ''}"
    return "a mapping"


def _is_null(node: Node | None) -> bool:
    return node is None or (isinstance(node, ScalarNode) and node.tag == _NULL)


def _check_tag(ctx: _Ctx, node: Node, path: str) -> None:
    ok = {ScalarNode: _PLAIN_TAGS, SequenceNode: {_SEQ}, MappingNode: {_MAP}}[type(node)]
    if node.tag not in ok:
        ctx.fail(path, _line(node), f"unsupported YAML tag {node.tag!r}; plain values only")


def _mapping(ctx: _Ctx, node: Node, path: str, allowed, required=(), what="a mapping"):
    """Check a mapping node; return {key: (key_node, value_node)} in file order.

    Unknown, duplicate and non-string keys are errors; required keys must be present and not
    null. Every key is noted in ``ctx.line_of`` (line of the key for collections, of the value
    for scalars).
    """
    if not isinstance(node, MappingNode):
        ctx.fail(path, _line(node), f"must be {what}, got {_describe(node)}")
    _check_tag(ctx, node, path)
    out: dict[str, tuple[Node, Node]] = {}
    for knode, vnode in node.value:
        if not isinstance(knode, ScalarNode) or knode.tag not in (
            _STR,
            _INT,
            _FLOAT,
            _BOOL,
            _NULL,
            _MERGE,
        ):
            ctx.fail(path, _line(knode), f"keys must be plain names, got {_describe(knode)}")
        key = knode.value
        sub = f"{path}.{key}" if path else key
        if knode.tag == _MERGE or (knode.style is None and key == "<<"):
            ctx.fail(
                sub,
                _line(knode),
                "YAML merge keys ('<<') are not supported; use variants or write the keys out",
            )
        if key in out:
            ctx.fail(sub, _line(knode), f"duplicate key (first on line {_line(out[key][0])})")
        if key not in allowed:
            ctx.fail(sub, _line(knode), f"unknown key {key!r}; allowed: {', '.join(allowed)}")
        out[key] = (knode, vnode)
        ctx.note(sub, _line(vnode) if isinstance(vnode, ScalarNode) else _line(knode))
    for key in required:
        if key not in out or _is_null(out[key][1]):
            sub = f"{path}.{key}" if path else key
            line = _line(out[key][1]) if key in out else ctx.line_of.get(path, _line(node))
            ctx.fail(sub, line, f"is required in {path}" if path else "is required")
    return out


def _value(m: dict, key: str) -> Node | None:
    """The value node of ``key``, or None when absent or null."""
    if key not in m or _is_null(m[key][1]):
        return None
    return m[key][1]


def _range_text(lo, hi, lo_open, hi_open) -> str:
    if lo is not None and hi is not None:
        return f" in {'(' if lo_open else '['}{_fmt(lo)}, {_fmt(hi)}{')' if hi_open else ']'}"
    if lo is not None:
        return f" {'>' if lo_open else '>='} {_fmt(lo)}"
    if hi is not None:
        return f" {'<' if hi_open else '<='} {_fmt(hi)}"
    return ""


def _in_range(x, lo, hi, lo_open, hi_open) -> bool:
    if lo is not None and (x <= lo if lo_open else x < lo):
        return False
    return not (hi is not None and (x >= hi if hi_open else x > hi))


def _number(ctx, node, path, lo=None, hi=None, lo_open=False, hi_open=False, alt="") -> float:
    """A finite number (not a boolean) within the given range.

    ``alt`` (e.g. ``"'auto' or "``) is put in front of the description of what is allowed.
    """
    what = f"must be {alt}a number{_range_text(lo, hi, lo_open, hi_open)}"
    if not isinstance(node, ScalarNode):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    _check_tag(ctx, node, path)
    try:
        x = _scalar(node)
    except (ValueError, OverflowError, TypeError):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)} (unreadable number)")
    if isinstance(x, bool) or not isinstance(x, int | float):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    try:
        x = float(x)
    except OverflowError:
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)} (too large)")
    if not math.isfinite(x):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)} (not finite)")
    if not _in_range(x, lo, hi, lo_open, hi_open):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    return x


def _integer(ctx, node, path, lo=None, hi=None) -> int:
    what = f"must be an integer{_range_text(lo, hi, False, False)}"
    if not isinstance(node, ScalarNode):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    _check_tag(ctx, node, path)
    if node.tag != _INT:
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    try:
        x = _scalar(node)
    except (ValueError, OverflowError):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)} (unreadable number)")
    if not _in_range(x, lo, hi, False, False):
        ctx.fail(path, _line(node), f"{what}, got {_describe(node)}")
    return int(x)


def _string(ctx, node, path, pattern=None, allowed_text="a string") -> str:
    if (
        not isinstance(node, ScalarNode)
        or node.tag != _STR
        or (node.style is None and _EXP_FLOAT.fullmatch(node.value))
    ):
        hint = "; quote it" if isinstance(node, ScalarNode) and node.tag != _NULL else ""
        ctx.fail(path, _line(node), f"must be {allowed_text}, got {_describe(node)}{hint}")
    s = node.value
    if not s.strip():
        ctx.fail(path, _line(node), f"must be {allowed_text}, got an empty string")
    if pattern is not None and not re.fullmatch(pattern, s):
        ctx.fail(path, _line(node), f"must be {allowed_text}, got {_describe(node)}")
    return s


def _word(node: Node) -> str | None:
    """The text of a plain or quoted word scalar, as written (so ``off`` stays ``off``)."""
    if isinstance(node, ScalarNode) and node.tag in (_STR, _BOOL):
        return node.value
    return None


def _choice(ctx, node, path, choices) -> str:
    word = _word(node)
    if word not in choices:
        ctx.fail(path, _line(node), f"must be one of {', '.join(choices)}, got {_describe(node)}")
    return word


def _choice_or_number(ctx, node, path, choices, **rng):
    """One of the words ``choices``, or a number in the range ``rng`` (see :func:`_number`)."""
    word = _word(node)
    if word in choices:
        return word
    alt = " or ".join(map(repr, choices)) + " or "
    if isinstance(node, ScalarNode) and word is None:  # int, float, null
        return _number(ctx, node, path, alt=alt, **rng)
    if isinstance(node, ScalarNode) and node.style is None and _EXP_FLOAT.fullmatch(node.value):
        return _number(ctx, node, path, alt=alt, **rng)
    what = _range_text(
        rng.get("lo"), rng.get("hi"), rng.get("lo_open", False), rng.get("hi_open", False)
    )
    ctx.fail(path, _line(node), f"must be {alt}a number{what}, got {_describe(node)}")


def _sequence(ctx, node, path, what, lengths=None, min_len=None) -> list[Node]:
    line = ctx.line_of.get(path, _line(node))  # the key's line for a block list
    if not isinstance(node, SequenceNode):
        ctx.fail(path, line, f"must be {what}, got {_describe(node)}")
    _check_tag(ctx, node, path)
    n = len(node.value)
    if lengths is not None and n not in lengths:
        ctx.fail(path, line, f"must be {what}, got {_describe(node)}")
    if min_len is not None and n < min_len:
        ctx.fail(path, line, f"must be {what}, got {_describe(node)}")
    return node.value


def _vector(ctx, node, path, lengths, what, **rng) -> list[float]:
    items = _sequence(ctx, node, path, what, lengths=lengths)
    out = []
    for i, item in enumerate(items):
        sub = f"{path}[{i}]"
        ctx.note(sub, _line(item))
        out.append(_number(ctx, item, sub, **rng))
    return out


def _angle_deg(ctx, node, path, **rng) -> float:
    return _number(ctx, node, path, **rng) * _DEG


# --------------------------------------------------------------------------------------------
# Sections
# --------------------------------------------------------------------------------------------

#: Top-level keys, in reading order, each with whether a variant may override it.
_TOP_LEVEL = (
    ("name", False),
    ("description", False),
    ("hopmission", False),  # the mission-format version (1); marks the file for pytest
    ("seed", False),
    ("gravity", True),
    ("terrain", True),
    ("robot", True),
    ("guidance", True),
    ("bounce", True),
    ("planner", True),
    ("waypoints", True),
    ("expect", True),
    ("dispersions", False),
    ("navigation", True),
    ("variants", False),
)
_TOP_KEYS = tuple(k for k, _ in _TOP_LEVEL)
_VARIANT_KEYS = ("label",) + tuple(k for k, in_variant in _TOP_LEVEL if in_variant)
_NAME_RE = r"[A-Za-z0-9._-]{1,100}"


def _gravity(ctx: _Ctx, node: Node) -> float:
    if isinstance(node, MappingNode):
        m = _mapping(ctx, node, "gravity", ("earth_fraction",), required=("earth_fraction",))
        lo, hi = EARTH_FRACTION_RANGE
        f = _number(ctx, m["earth_fraction"][1], "gravity.earth_fraction", lo=lo, hi=hi)
        return EARTH_GRAVITY * f
    lo, hi = GRAVITY_RANGE
    return _number(ctx, node, "gravity", lo=lo, hi=hi, alt="{earth_fraction: f} or ")


# A section (robot:, guidance:, ...) is a table of its keys: YAML key → reader → field of the
# section's dataclass. A reader is ``read(ctx, value_node, field_path) -> value``; the keys are
# read in the table's order (the first bad one is reported) and listed in that order in the
# "unknown key" message. Adding a key is one row.

Reader = Callable[[_Ctx, Node, str], Any]

#: Choices of ``guidance.time_to_go`` (the time-to-go estimators of the guidance laws).
TIME_TO_GO_CHOICES = TIME_TO_GO_MODES
#: Choices of ``bounce.model`` (the impact rules of the bounce chain).
BOUNCE_MODEL_CHOICES = BOUNCE_MODELS


@dataclass(frozen=True)
class _Key:
    """One key of a section: the YAML key, its reader and the dataclass field (default: key)."""

    key: str
    read: Reader
    attr: str = ""


@dataclass(frozen=True)
class _Section:
    """A mapping section: the dataclass it builds and its keys, in reading order."""

    cls: type
    keys: tuple[_Key, ...]

    @property
    def allowed(self) -> tuple[str, ...]:
        return tuple(k.key for k in self.keys)

    def json_schema(self, required=()) -> dict:
        """The JSON Schema of the mapping: every key with its reader's schema (a key that may
        also be null: null means its default), nothing else."""
        props = {k.key: {"anyOf": [getattr(k.read, "json_schema", {}), {"type": "null"}]}
                 for k in self.keys}
        out = {"type": "object", "properties": props, "additionalProperties": False}
        if required:
            out["required"] = list(required)
        return out

    def read(self, ctx: _Ctx, node: Node, path: str):
        """Check the mapping at ``path`` and build the dataclass (absent/null keys: defaults)."""
        m = _mapping(ctx, node, path, self.allowed)
        kw: dict[str, Any] = {}
        for k in self.keys:
            if (v := _value(m, k.key)) is not None:
                kw[k.attr or k.key] = k.read(ctx, v, f"{path}.{k.key}")
        return self.cls(**kw)


def _schema(read: Reader, schema: dict) -> Reader:
    """``read`` carrying the JSON Schema of what it accepts (``read.json_schema``,
    :mod:`hopmission.planner.schema`)."""
    read.json_schema = schema
    return read


def _range_schema(kind, lo=None, hi=None, lo_open=False, hi_open=False):
    """The JSON Schema of a number (``kind``: ``"number"``, ``"integer"``) in a range."""
    out = {"type": kind}
    if lo is not None:
        out["exclusiveMinimum" if lo_open else "minimum"] = lo
    if hi is not None:
        out["exclusiveMaximum" if hi_open else "maximum"] = hi
    return out


def _num(**rng) -> Reader:
    """A number in the range ``rng`` (see :func:`_number`)."""
    return _schema(lambda ctx, v, p: _number(ctx, v, p, **rng), _range_schema("number", **rng))


def _deg(**rng) -> Reader:
    """An angle in degrees within ``rng``, read as radians."""
    return _schema(lambda ctx, v, p: _angle_deg(ctx, v, p, **rng),
                   {**_range_schema("number", **rng), "description": "degrees"})


def _int(**rng) -> Reader:
    """An integer in the range ``rng``."""
    return _schema(lambda ctx, v, p: _integer(ctx, v, p, **rng), _range_schema("integer", **rng))


def _bool(ctx, v, p) -> bool:
    """``true`` or ``false``."""
    if isinstance(v, ScalarNode) and v.tag == _BOOL:
        return bool(_CONSTRUCTOR.construct_yaml_bool(v))
    ctx.fail(p, _line(v), f"must be true or false, got {_describe(v)}")


_bool.json_schema = {"type": "boolean"}


def _words_schema(choices) -> dict:
    """The JSON Schema of one of the words ``choices``; a word YAML 1.1 reads as a boolean
    (``off``, ``on``, ``yes``, ``no``), which the loader takes as the word, may be that
    boolean too."""
    bools = {"off": False, "no": False, "on": True, "yes": True}
    extra = [bools[c] for c in choices if c in bools]
    return {"enum": list(choices) + extra}


def _one_of(choices) -> Reader:
    """One of the words ``choices``."""
    return _schema(lambda ctx, v, p: _choice(ctx, v, p, choices), _words_schema(choices))


def _word_or_num(choices, **rng) -> Reader:
    """One of the words ``choices`` or a number in ``rng``."""
    return _schema(lambda ctx, v, p: _choice_or_number(ctx, v, p, choices, **rng),
                   {"anyOf": [_words_schema(choices), _range_schema("number", **rng)]})


def _word_or_deg(choices, **rng) -> Reader:
    """One of the words ``choices`` or an angle in degrees within ``rng``, read as radians."""

    def read(ctx, v, p):
        a = _choice_or_number(ctx, v, p, choices, **rng)
        return a if a in choices else a * _DEG

    return _schema(read, {"anyOf": [_words_schema(choices),
                                    {**_range_schema("number", **rng),
                                     "description": "degrees"}]})


def _deg_pair(what, names, **rng) -> Reader:
    """A list ``[lo, hi]`` of degrees within ``rng``, ``lo < hi``; read as radians."""

    def read(ctx, v, p):
        lo, hi = _vector(ctx, v, p, (2,), what, **rng)
        if not lo < hi:
            ctx.fail(p, _line(v), f"{names[0]} must be less than {names[1]}, got "
                     f"[{_fmt(lo)}, {_fmt(hi)}]")
        return (lo * _DEG, hi * _DEG)

    return _schema(read, {"type": "array", "items": _range_schema("number", **rng),
                          "minItems": 2, "maxItems": 2, "description": f"degrees: {what}"})


def _sub(section: _Section) -> Reader:
    """A nested section."""
    return _schema(lambda ctx, v, p: section.read(ctx, v, p), section.json_schema())


def _replaced(message) -> Reader:
    """A key that is no longer read: its use fails with ``message`` (naming its successor)."""
    return _schema(lambda ctx, v, p: ctx.fail(p, _line(v), f"{message}, got {_describe(v)}"),
                   {"not": {}, "description": message})


_NAV_IMU = _Section(ImuModel, (
    _Key("rate", _num(lo=0, hi=10000, lo_open=True)),
    _Key("accel_noise", _num(lo=0)),
    _Key("accel_bias", _num(lo=0)),
    _Key("accel_bias_walk", _num(lo=0)),
    _Key("gyro_noise_deg", _deg(lo=0), "gyro_noise"),
    _Key("gyro_bias_deg", _deg(lo=0), "gyro_bias"),
    _Key("gyro_bias_walk_deg", _deg(lo=0), "gyro_bias_walk"),
))
_NAV_THRUSTER = _Section(ThrusterModel, (
    _Key("attitude_error_deg", _deg(lo=0, hi=30), "attitude_error"),
    _Key("slew_rate_deg", _deg(lo=0, lo_open=True), "slew_rate"),
    _Key("max_accel", _num(lo=0, lo_open=True)),
))
_NAV_BEACON = _Section(BeaconModel, (
    _Key("position", _schema(
        lambda ctx, v, p: tuple(_vector(ctx, v, p, (3,), "a list [x, y, z]")),
        {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3})),
    _Key("rate", _num(lo=0, lo_open=True)),
    _Key("range_noise", _num(lo=0, lo_open=True)),
    _Key("bearing_noise_deg", _deg(lo=0, hi=90, lo_open=True), "bearing_noise"),
    _Key("rest_fixes", _int(lo=0, hi=10000)),
))
_NAV_ALTIMETER = _Section(AltimeterModel, (
    _Key("rate", _num(lo=0, lo_open=True)),
    _Key("noise", _num(lo=0, lo_open=True)),
))


def _beacon(ctx, v, p):
    """``navigation.beacon``: its position is required."""
    _mapping(ctx, v, p, _NAV_BEACON.allowed, required=("position",))
    return _NAV_BEACON.read(ctx, v, p)


_beacon.json_schema = _NAV_BEACON.json_schema(required=("position",))


SECTIONS: dict[str, _Section] = {
    "robot": _Section(RobotConfig, (
        _Key("launch_angle_deg", _deg(lo=0, hi=90, lo_open=True, hi_open=True), "launch_angle"),
        _Key("launch_speed",
             _word_or_num(("ballistic", "seed"), lo=0, lo_open=True, hi=MAX_SPEED)),
        _Key("max_lateral_accel", _num(lo=0, lo_open=True, hi=MAX_ACCEL)),
        _Key("thruster_elevation_deg",
             _deg_pair("a list [θ_min, θ_max] of degrees", ("θ_min", "θ_max"), lo=-180, hi=180),
             "thruster_elevation"),
        _Key("max_launch_speed", _num(lo=0, lo_open=True, hi=MAX_SPEED)),
        _Key("shape", _one_of(tuple(BODY_SHAPES))),
        _Key("radius", _num(lo=0, lo_open=True, hi=10)),
        _Key("inertia", _word_or_num(("solid", "locked"), lo=0, lo_open=True, hi=10)),
        # the one vocabulary of launch errors in a file is dispersions:
        _Key("launch_dispersion", _replaced(
            "replaced: launch errors must be given in the top-level dispersions: "
            "(launch_angle_deg, launch_heading_deg, launch_speed in m/s; `hopmission plan "
            "--seed N` flies one dispersed run, `hopmission montecarlo` many)")),
    )),
    "guidance": _Section(GuidanceConfig, (
        _Key("order", _int(lo=0, hi=6)),
        _Key("time_to_go", _one_of(TIME_TO_GO_CHOICES)),
    )),
    "bounce": _Section(BounceConfig, (
        _Key("model", _one_of(BOUNCE_MODEL_CHOICES)),
        _Key("stop_speed", _num(lo=1e-3, hi=MAX_SPEED)),
        _Key("max_bounces", _int(lo=0, hi=1000)),
        _Key("friction", _num(lo=0, hi=5)),
        _Key("rolling_resistance", _num(lo=0, hi=5)),
        _Key("tangential_restitution", _num(lo=-1, hi=1)),
    )),
    "planner": _Section(PlannerConfig, (
        _Key("impact_angle_deg", _word_or_deg(("auto",), lo=-90, hi=0, hi_open=True),
             "impact_angle"),
        _Key("impact_angle_range_deg",
             _deg_pair("a list [lo, hi] of degrees in [-90, 0)", ("lo", "hi"), lo=-90, hi=0,
                       hi_open=True),
             "impact_angle_range"),
        _Key("candidates", _int(lo=2, hi=1000)),
        _Key("aim", _one_of(("waypoint", "compensate"))),
        _Key("max_landing_slope_deg", _deg(lo=0, hi=90, lo_open=True, hi_open=True),
             "max_landing_slope"),
        _Key("routing", _one_of(("auto", "off"))),
        _Key("objective", _one_of(("nominal", "robust"))),
        _Key("risk_quantile", _num(lo=0, hi=1, lo_open=True, hi_open=True)),
        _Key("approach", _one_of(("direct", "auto"))),
        _Key("tolerance", _num(lo=0, lo_open=True, hi=1000)),
        _Key("replan", _bool),
        _Key("max_corrections", _int(lo=0, hi=20)),
    )),
    "expect": _Section(Expect, tuple(
        _Key(t.key, _int(lo=0) if t.integer else _num(lo=0)) for t in THRESHOLDS
    )),
    "dispersions": _Section(Dispersions, (
        _Key("launch_angle_deg", _deg(lo=0, hi=30), "launch_angle"),
        _Key("launch_heading_deg", _deg(lo=0, hi=30), "launch_heading"),
        _Key("launch_speed", _num(lo=0, hi=100)),
        _Key("restitution", _num(lo=0, hi=0.5)),
        _Key("start_position", _num(lo=0, hi=100)),
        _Key("thrust_scale", _num(lo=0, hi=0.25)),
        _Key("terrain_height", _num(lo=0, hi=100)),
        _Key("friction", _num(lo=0, hi=2)),
    )),
    "navigation": _Section(NavSettings, (
        _Key("imu", _sub(_NAV_IMU)),
        _Key("thruster", _sub(_NAV_THRUSTER)),
        _Key("beacon", _beacon),
        _Key("altimeter", _sub(_NAV_ALTIMETER)),
        _Key("position_sigma", _num(lo=0)),
        _Key("launch_velocity_sigma", _num(lo=0)),
        _Key("guidance_rate", _num(lo=0, hi=10000, lo_open=True)),
    )),
}
"""The mapping sections of a mission file: name → keys → reader → dataclass field."""


def _section(ctx: _Ctx, m: dict, name: str, default=None):
    """The dataclass of section ``name`` of the top-level mapping ``m``, or ``default``."""
    node = _value(m, name)
    return default if node is None else SECTIONS[name].read(ctx, node, name)


# ---- terrain -------------------------------------------------------------------------------

_TERRAIN_KEYS = {
    "flat": ("type", "z", "restitution"),
    "profile": ("type", "origin", "toward", "heading_deg", "stations", "half_width", "restitution"),
    "points": ("type", "points", "restitution"),
    "heightmap": ("type", "file", "key", "cell_size", "origin", "z_scale", "offset",
                  "restitution", "coordinates", "band", "window", "nodata", "decimate"),
}
_DEFAULT_RESTITUTION = 0.6


def _restitution(ctx, node, path) -> float:
    return _number(ctx, node, path, lo=0, hi=1, lo_open=True)


def _restitution_list(ctx, node, path, count: int, per: str) -> float | list[float]:
    """A scalar or a list of ``count`` restitutions (one per ``per``)."""
    if isinstance(node, SequenceNode):
        items = _sequence(
            ctx,
            node,
            path,
            f"a number in (0, 1] or a list of {count} (one per {per})",
            lengths=(count,),
        )
        out = []
        for i, item in enumerate(items):
            ctx.note(f"{path}[{i}]", _line(item))
            out.append(_restitution(ctx, item, f"{path}[{i}]"))
        return out
    if isinstance(node, ScalarNode) and node.tag in (_INT, _FLOAT, _BOOL, _STR):
        return _restitution(ctx, node, path)
    ctx.fail(
        path,
        _line(node),
        f"must be a number in (0, 1] or a list of {count} (one per {per}), got {_describe(node)}",
    )


def _resolve(ctx: _Ctx, node: Node, path: str) -> Path:
    name = _string(ctx, node, path, allowed_text="a file path (a string)")
    p = Path(name).expanduser()
    if not p.is_absolute():
        p = ctx.base_dir / p
    if not p.is_file():
        ctx.fail(path, _line(node), f"file {name!r} not found (looked for {p})")
    return p


def _load_grid(ctx: _Ctx, node: Node, path: str, key: str | None) -> tuple[np.ndarray, Path]:
    """Read a grid file named by ``node`` with :meth:`Terrain.load_grid`; errors name ``path``."""
    file = _resolve(ctx, node, path)
    try:
        grid = Terrain.load_grid(file, key=key, field=path)
    except FieldError as exc:
        ctx.fail(path, _line(node), _one_line(exc.reason))
    return np.asarray(grid, dtype=float), file


def _terrain(ctx: _Ctx, node: Node, waypoints: Node | None = None) -> tuple[Terrain, dict]:
    p = "terrain"
    if not isinstance(node, MappingNode):
        ctx.fail(
            p,
            _line(node),
            f"must be a mapping with a type ({', '.join(_TERRAIN_KEYS)}), got {_describe(node)}",
        )
    raw = {k.value: (k, v) for k, v in node.value if isinstance(k, ScalarNode)}
    if "type" not in raw or _is_null(raw["type"][1]):
        ctx.fail(
            f"{p}.type",
            ctx.line_of.get(p, _line(node)),
            f"is required: one of {', '.join(_TERRAIN_KEYS)}",
        )
    kind = _choice(ctx, raw["type"][1], f"{p}.type", tuple(_TERRAIN_KEYS))
    m = _mapping(ctx, node, p, _TERRAIN_KEYS[kind])
    spec: dict[str, Any] = {"type": kind}
    line = ctx.line_of.get(p, _line(node))

    def build(factory, *args, **kwargs) -> Terrain:
        try:
            return factory(*args, **kwargs)
        except FieldError as exc:
            field = f"{p}.{exc.field}"
            ctx.fail(field, _lookup_line(ctx.line_of, field, line), _one_line(exc.reason))
        except ValueError as exc:  # MissionError is a ValueError
            ctx.fail(p, line, _one_line(str(exc)))

    if kind == "flat":
        z = _number(ctx, v, f"{p}.z", **_COORD) if (v := _value(m, "z")) is not None else 0.0
        mu = (
            _restitution(ctx, v, f"{p}.restitution")
            if (v := _value(m, "restitution")) is not None
            else _DEFAULT_RESTITUTION
        )
        spec.update(z=z, restitution=mu)
        return build(Terrain.flat, z, mu), spec

    if kind == "profile":
        origin = _vector(ctx, _required(ctx, m, p, "origin"), f"{p}.origin", (2,), "[x, y]",
                         **_COORD)
        has_toward, has_heading = (
            _value(m, "toward") is not None,
            _value(m, "heading_deg") is not None,
        )
        if has_toward == has_heading:
            ctx.fail(
                p,
                line,
                "give exactly one of toward: [x, y] or heading_deg: number"
                f" (got {'both' if has_toward else 'neither'})",
            )
        toward = heading = None
        if has_toward:
            toward = _vector(ctx, m["toward"][1], f"{p}.toward", (2,), "[x, y]", **_COORD)
            if math.hypot(toward[0] - origin[0], toward[1] - origin[1]) < 1e-9:
                ctx.fail(
                    f"{p}.toward",
                    _line(m["toward"][1]),
                    "must differ from origin (it gives the direction of the section), "
                    f"got [{_fmt(toward[0])}, {_fmt(toward[1])}]",
                )
            spec["toward"] = toward
        else:
            heading_deg = _number(ctx, m["heading_deg"][1], f"{p}.heading_deg", lo=-360, hi=360)
            heading = heading_deg * _DEG
            spec["heading_deg"] = heading_deg
        snode = _required(ctx, m, p, "stations")
        items = _sequence(
            ctx, snode, f"{p}.stations", "a list of at least 2 [s, z] stations", min_len=2
        )
        stations = []
        for i, item in enumerate(items):
            sub = f"{p}.stations[{i}]"
            ctx.note(sub, _line(item))
            s, z = _vector(ctx, item, sub, (2,), "[s, z] (distance along the section, height)",
                           **_COORD)
            if stations and not s > stations[-1][0]:
                ctx.fail(
                    sub,
                    _line(item),
                    f"s must increase along the section, got s = "
                    f"{_fmt(s)} after {_fmt(stations[-1][0])}",
                )
            stations.append((s, z))
        half = (
            _number(ctx, v, f"{p}.half_width", lo=0, lo_open=True, hi=MAX_COORD)
            if (v := _value(m, "half_width")) is not None
            else 50.0
        )
        mu = (
            _restitution_list(ctx, v, f"{p}.restitution", len(stations) - 1, "segment")
            if (v := _value(m, "restitution")) is not None
            else _DEFAULT_RESTITUTION
        )
        spec.update(
            origin=origin, stations=[list(s) for s in stations], half_width=half, restitution=mu
        )
        return build(
            Terrain.profile,
            origin,
            np.array(stations, dtype=float),
            half,
            mu,
            toward=toward,
            heading=heading,
        ), spec

    if kind == "points":
        pnode = _required(ctx, m, p, "points")
        items = _sequence(
            ctx, pnode, f"{p}.points", "a list of at least 3 [x, y, z] points", min_len=3
        )
        pts = []
        for i, item in enumerate(items):
            sub = f"{p}.points[{i}]"
            ctx.note(sub, _line(item))
            pts.append(_vector(ctx, item, sub, (3,), "[x, y, z]", **_COORD))
        mu = (
            _restitution_list(ctx, v, f"{p}.restitution", len(pts), "point")
            if (v := _value(m, "restitution")) is not None
            else _DEFAULT_RESTITUTION
        )
        spec.update(points=pts, restitution=mu)
        return build(Terrain.points, np.array(pts, dtype=float), mu), spec

    # heightmap
    fnode = _required(ctx, m, p, "file")
    file = _resolve(ctx, fnode, f"{p}.file")
    if is_raster(file):
        return _raster_heightmap(ctx, m, p, fnode, file, build, waypoints, spec)
    for k in _RASTER_ONLY:
        if (v := _value(m, k)) is not None:
            ctx.fail(f"{p}.{k}", ctx.line_of.get(f"{p}.{k}", _line(v)),
                     f"only for a raster file (GeoTIFF or another GDAL format); "
                     f"{file.name} is a numpy grid")
    if (v := _value(m, "coordinates")) is not None:
        if _choice(ctx, v, f"{p}.coordinates", _COORDINATES) != "local":
            ctx.fail(f"{p}.coordinates", _line(v),
                     f"map needs a raster file with a map frame (GeoTIFF or another GDAL "
                     f"format); {file.name} is a numpy grid, so coordinates are local")
    key = _string(ctx, v, f"{p}.key") if (v := _value(m, "key")) is not None else None
    grid = _read_grid(ctx, fnode, f"{p}.file", key, file)
    if grid.ndim != 2 or min(grid.shape) < 2:
        ctx.fail(
            f"{p}.file",
            _line(fnode),
            f"must hold a 2-D grid of at least 2 x 2 heights, got shape {grid.shape}",
        )
    if not np.all(np.isfinite(grid)):
        ctx.fail(f"{p}.file", _line(fnode), "heights must be finite (found NaN or inf)")
    cell: float | list[float] = 1.0
    c_lo, c_hi = CELL_SIZE_RANGE
    if (v := _value(m, "cell_size")) is not None:
        if isinstance(v, SequenceNode):
            cell = _vector(ctx, v, f"{p}.cell_size", (2,), "a number or [dx, dy]", lo=c_lo, hi=c_hi)
        else:
            cell = _number(ctx, v, f"{p}.cell_size", lo=c_lo, hi=c_hi, alt="[dx, dy] or ")
    origin = (
        _vector(ctx, v, f"{p}.origin", (2,), "[x, y]", **_COORD)
        if (v := _value(m, "origin")) is not None
        else [0.0, 0.0]
    )
    z_scale, offset = _z_scale_offset(ctx, m, p, grid, fnode)
    mu: float | np.ndarray = _DEFAULT_RESTITUTION
    spec_mu: float | str = _DEFAULT_RESTITUTION
    if (v := _value(m, "restitution")) is not None:
        if isinstance(v, ScalarNode) and v.tag == _STR and not _EXP_FLOAT.fullmatch(v.value):
            grid_mu, mu_file = _load_grid(ctx, v, f"{p}.restitution", None)
            if grid_mu.shape != grid.shape:
                ctx.fail(
                    f"{p}.restitution",
                    _line(v),
                    f"grid {mu_file.name} has shape {grid_mu.shape}, the heightmap "
                    f"{grid.shape}; they must match",
                )
            if not (grid_mu.min() > 0 and grid_mu.max() <= 1):
                ctx.fail(
                    f"{p}.restitution",
                    _line(v),
                    f"values in {mu_file.name} must be in (0, 1], got "
                    f"[{_fmt(grid_mu.min())}, {_fmt(grid_mu.max())}]",
                )
            mu, spec_mu = grid_mu, str(mu_file)
        else:
            mu = spec_mu = _number(
                ctx, v, f"{p}.restitution", lo=0, hi=1, lo_open=True, alt="a file path or "
            )
    spec.update(file=str(file), cell_size=cell, origin=origin, z_scale=z_scale, restitution=spec_mu)
    if offset != 0.0:
        spec["offset"] = offset
    if key is not None:
        spec["key"] = key
    return build(Terrain.heightmap, grid, cell, origin, z_scale, mu, offset=offset), spec


#: Heightmap keys that only a raster file takes.
_RASTER_ONLY = ("band", "window", "nodata", "decimate")
#: Heightmap keys that a raster file does not take (its header gives them).
_NUMPY_ONLY = ("key", "cell_size")
#: How waypoints (and a window) are written: ``terrain.coordinates``.
_COORDINATES = ("map", "local")
#: Range of map coordinates (m): projected northings reach 1e7.
MAX_MAP_COORD = 1e8
#: The default window: the waypoints' box widened by this (m), and by at least
#: :data:`WINDOW_MARGIN_CELLS` cells.
WINDOW_MARGIN = 100.0
#: The least margin of the default window, in cells.
WINDOW_MARGIN_CELLS = 16


def _read_grid(ctx, node, path, key, file):
    try:
        grid = Terrain.load_grid(file, key=key, field=path)
    except FieldError as exc:
        ctx.fail(path, _line(node), _one_line(exc.reason))
    return np.asarray(grid, dtype=float)


def _z_scale_offset(ctx, m, p, grid, fnode):
    """``z_scale`` and ``offset`` of a heightmap, the scaled heights checked within ±1e6 m."""
    z_scale = (
        _number(ctx, v, f"{p}.z_scale", lo=Z_SCALE_RANGE[0], hi=Z_SCALE_RANGE[1])
        if (v := _value(m, "z_scale")) is not None
        else 1.0
    )
    offset = (
        _number(ctx, v, f"{p}.offset", **_COORD) if (v := _value(m, "offset")) is not None
        else 0.0
    )
    fin = grid[np.isfinite(grid)]
    top = (max(abs(float(fin.max()) * z_scale + offset), abs(float(fin.min()) * z_scale + offset))
           if fin.size else 0.0)
    if top > MAX_COORD:
        znode = _value(m, "z_scale") or _value(m, "offset")
        what = "heights × z_scale + offset" if _value(m, "offset") else "heights × z_scale"
        ctx.fail(f"{p}.z_scale" if _value(m, "z_scale") else (
            f"{p}.offset" if _value(m, "offset") else f"{p}.file"), _line(znode or fnode),
            f"{what} reach {_fmt(top)} m; they must be within ±{_fmt(MAX_COORD)} m")
    return z_scale, offset


def _waypoint_box(ctx, wnode):
    """The box ``(xmin, ymin, xmax, ymax)`` of the waypoints as written (numbers that read as
    such; the waypoints are validated later), or None."""
    xs, ys = [], []
    items = wnode.value if isinstance(wnode, SequenceNode) else []
    for item in items:
        at = item
        if isinstance(item, MappingNode):
            at = next((v for k, v in item.value if isinstance(k, ScalarNode) and k.value == "at"),
                      None)
        if not isinstance(at, SequenceNode) or len(at.value) not in (2, 3):
            continue
        try:
            x, y = (float(_scalar(n)) for n in at.value[:2])
        except (TypeError, ValueError, AttributeError, OverflowError):
            continue
        if math.isfinite(x) and math.isfinite(y):
            xs.append(x)
            ys.append(y)
    if not xs:
        return None
    return min(xs), min(ys), max(xs), max(ys)


def _raster_heightmap(ctx, m, p, fnode, file, build, wnode, spec):
    """A heightmap read from a GDAL raster (:mod:`.terrain.raster`): header, window, data."""
    for k in _NUMPY_ONLY:
        if (v := _value(m, k)) is not None:
            ctx.fail(f"{p}.{k}", ctx.line_of.get(f"{p}.{k}", _line(v)),
                     f"not for a raster file: {file.name} gives its cell size and "
                     f"orientation in its geotransform")
    cnode = _value(m, "coordinates")
    if cnode is None:
        ctx.fail(f"{p}.coordinates", ctx.line_of.get(p, _line(fnode)),
                 "is required with a raster file: map (waypoints and window in the raster's "
                 "CRS) or local (metres from the grid's origin)")
    coords = _choice(ctx, cnode, f"{p}.coordinates", _COORDINATES)
    band = _integer(ctx, v, f"{p}.band", lo=1, hi=65535) if (v := _value(m, "band")) else 1
    origin = (
        _vector(ctx, v, f"{p}.origin", (2,), "[x, y]", **_COORD)
        if (v := _value(m, "origin")) is not None
        else [0.0, 0.0]
    )
    nodata = (_number(ctx, v, f"{p}.nodata") if (v := _value(m, "nodata")) is not None
              else None)
    try:
        h = open_header(file, field=f"{p}.file", band=band, origin=origin, nodata=nodata)
    except FieldError as exc:
        ctx.fail(exc.field, _lookup_line(ctx.line_of, exc.field, _line(fnode)),
                 _one_line(exc.reason))
    frame = h.frame
    wpath = f"{p}.window"
    win = _value(m, "window")
    margin = None
    box = None
    if win is None or isinstance(win, MappingNode):
        if win is not None:
            wm = _mapping(ctx, win, wpath, ("margin",), required=("margin",))
            margin = _number(ctx, wm["margin"][1], f"{wpath}.margin", lo=0, hi=MAX_COORD)
        else:
            margin = max(WINDOW_MARGIN, WINDOW_MARGIN_CELLS * max(h.dx, h.dy))
        wb = _waypoint_box(ctx, wnode)
        if wb is None:
            ctx.fail(wpath, ctx.line_of.get(wpath, ctx.line_of.get(p, _line(fnode))),
                     "the waypoints give no area to read; give window: [x_min, y_min, "
                     "x_max, y_max] or full")
        box = (wb[0] - margin, wb[1] - margin, wb[2] + margin, wb[3] + margin)
    elif _word(win) == "full":
        box = None
    elif isinstance(win, SequenceNode):
        lim = MAX_MAP_COORD if coords == "map" else MAX_COORD
        box = tuple(_vector(ctx, win, wpath, (4,), "[x_min, y_min, x_max, y_max] or full or "
                            "{margin: m}", lo=-lim, hi=lim))
        if not (box[0] < box[2] and box[1] < box[3]):
            ctx.fail(wpath, _line(win), f"must have x_min < x_max and y_min < y_max, got "
                                        f"[{', '.join(_fmt(b) for b in box)}]")
    else:
        ctx.fail(wpath, _line(win), f"must be [x_min, y_min, x_max, y_max], full or "
                                    f"{{margin: m}}, got {_describe(win)}")
    if box is None:
        span = (0, h.width - 1, 0, h.height - 1)
    else:
        if coords == "map":  # the local box around the map box's corners
            cx, cy = frame.to_local(np.array([box[0], box[2], box[2], box[0]]),
                                    np.array([box[1], box[1], box[3], box[3]]))
            box = (float(cx.min()), float(cy.min()), float(cx.max()), float(cy.max()))
        span = grid_span(h, box)
        if span is None:
            ctx.fail(wpath if win is not None else f"{p}.file",
                     _line(win) if win is not None else _line(fnode),
                     f"the window misses the raster {file.name} "
                     f"({_raster_extent_text(h, coords)})")
    i0, i1, j0, j1 = span
    step = 1
    if (v := _value(m, "decimate")) is not None:
        step = _integer(ctx, v, f"{p}.decimate", lo=1, hi=1000)
    read = span
    if step > 1:
        read = decimated(h, span, step)
        if read is None:
            ctx.fail(f"{p}.decimate", _line(v), f"keeps fewer than 2 x 2 of the window's "
                                                f"{j1 - j0 + 1} x {i1 - i0 + 1} grid points")
        i0, j0, kx, ky = read
        i1, j1 = i0 + (kx - 1) * step, j0 + (ky - 1) * step
    nxw, nyw = (i1 - i0) // step + 1, (j1 - j0) // step + 1
    n = nxw * nyw
    if n > MAX_GRID_ELEMENTS:
        ctx.fail(wpath if win is not None else f"{p}.file",
                 _line(win) if win is not None else _line(fnode),
                 f"the window covers {nyw} x {nxw} = {n} grid points of "
                 f"{file.name}{f' (one in {step})' if step > 1 else ''}, more than the limit of "
                 f"{MAX_GRID_ELEMENTS} (2048 x 2048); give a smaller window or decimate: n")
    try:
        grid = read_window(h, read, field=f"{p}.file", step=step)
    except FieldError as exc:
        ctx.fail(f"{p}.file", _line(fnode), _one_line(exc.reason))
    ok = np.isfinite(grid)
    if not (ok[:-1, :-1] & ok[:-1, 1:] & ok[1:, :-1] & ok[1:, 1:]).any():
        ctx.fail(wpath if win is not None else f"{p}.file",
                 _line(win) if win is not None else _line(fnode),
                 f"the window read of {file.name} ({j1 - j0 + 1} x {i1 - i0 + 1} grid points) "
                 f"holds no cell with data at its four corners (all no-data)")
    z_scale, offset = _z_scale_offset(ctx, m, p, grid, fnode)
    mu: float | np.ndarray = _DEFAULT_RESTITUTION
    spec_mu: float | str = _DEFAULT_RESTITUTION
    if (v := _value(m, "restitution")) is not None:
        if isinstance(v, ScalarNode) and v.tag == _STR and not _EXP_FLOAT.fullmatch(v.value):
            mpath = f"{p}.restitution"
            mu_file = _resolve(ctx, v, mpath)
            if not is_raster(mu_file):
                ctx.fail(mpath, _line(v), f"{mu_file.name} is a numpy grid; with a raster "
                                          f"heightmap the restitution map is a raster too "
                                          f"(it is read on the heightmap's window)")
            try:
                grid_mu = read_resampled(mu_file, h, read, mpath, step=step)
            except FieldError as exc:
                ctx.fail(mpath, _line(v), _one_line(exc.reason))
            with np.errstate(invalid="ignore"):
                bad = np.isfinite(grid_mu) & ~((grid_mu > 0) & (grid_mu <= 1))
            if bad.any():
                ctx.fail(mpath, _line(v), f"values in {mu_file.name} must be in (0, 1], got "
                                          f"{_fmt(grid_mu[bad][0])}")
            mu, spec_mu = grid_mu, str(mu_file)
        else:
            mu = spec_mu = _number(ctx, v, f"{p}.restitution", lo=0, hi=1, lo_open=True,
                                   alt="a file path or ")
    wx0 = origin[0] + i0 * h.dx
    wy0 = origin[1] + j0 * h.dy
    spec.update(file=str(file), coordinates=coords, band=band, origin=origin,
                cell_size=[h.dx * step, h.dy * step], z_scale=z_scale, restitution=spec_mu,
                window_grid=[i0, i1, j0, j1], map=frame, crs=frame.crs,
                vertical_units=h.units or "metre (not stated)", decimate=step)
    if offset != 0.0:
        spec["offset"] = offset
    if nodata is not None:
        spec["nodata"] = nodata
    if margin is not None:
        spec["window_margin"] = margin
    return build(Terrain.heightmap, grid, [h.dx * step, h.dy * step], [wx0, wy0], z_scale, mu,
                 offset=offset, nodata=True), spec


def _raster_extent_text(h, coords) -> str:
    """What a raster covers, in the coordinates of the mission's waypoints."""
    ox, oy = h.frame.origin
    xs = np.array([ox, ox + (h.width - 1) * h.dx])
    ys = np.array([oy, oy + (h.height - 1) * h.dy])
    if coords == "map":
        gx, gy = np.meshgrid(xs, ys)
        e, n = h.frame.to_map(gx.ravel(), gy.ravel())
        return (f"its grid points span E in [{e.min():.2f}, {e.max():.2f}], N in "
                f"[{n.min():.2f}, {n.max():.2f}] of {h.frame.crs}")
    return f"x in [{_fmt(xs[0])}, {_fmt(xs[1])}], y in [{_fmt(ys[0])}, {_fmt(ys[1])}]"


def _required(ctx: _Ctx, m: dict, path: str, key: str) -> Node:
    v = _value(m, key)
    if v is None:
        line = _line(m[key][1]) if key in m else ctx.line_of.get(path, 1)
        ctx.fail(f"{path}.{key}", line, f"is required in {path}")
    return v


# ---- waypoints -----------------------------------------------------------------------------


def _waypoints(ctx: _Ctx, node: Node, terrain: Terrain, spec: dict) -> tuple[Waypoint, ...]:
    items = _sequence(
        ctx, node, "waypoints", "a list of at least 2 waypoints (the first is the start)", min_len=2
    )
    out: list[Waypoint] = []
    frame = spec.get("map") if spec.get("coordinates") == "map" else None
    rng = {"lo": -MAX_MAP_COORD, "hi": MAX_MAP_COORD} if frame is not None else _COORD
    axes = "(E, N)" if frame is not None else "(x, y)"
    for i, item in enumerate(items):
        path = f"waypoints[{i}]"
        ctx.note(path, _line(item))
        angle = label = None
        if isinstance(item, MappingNode):
            m = _mapping(ctx, item, path, ("at", "impact_angle_deg", "label"), required=("at",))
            at_node, at_path = m["at"][1], f"{path}.at"
            if (v := _value(m, "impact_angle_deg")) is not None:
                if i == 0:
                    ctx.fail(
                        f"{path}.impact_angle_deg",
                        _line(v),
                        "not allowed on the start; an impact angle belongs to the hop "
                        "that arrives at a waypoint (waypoints[1] onward)",
                    )
                angle = _angle_deg(ctx, v, f"{path}.impact_angle_deg", lo=-90, hi=0, hi_open=True)
            if (v := _value(m, "label")) is not None:
                label = _string(ctx, v, f"{path}.label")
        elif isinstance(item, SequenceNode):
            at_node, at_path = item, path
        else:
            ctx.fail(
                path,
                _line(item),
                "must be [x, y], [x, y, z] or {at: [x, y], "
                f"impact_angle_deg: ..., label: ...}}, got "
                f"{_describe(item)}",
            )
        xyz = _vector(ctx, at_node, at_path, (2, 3), "[x, y] or [x, y, z]", **rng)
        x, y = xyz[0], xyz[1]
        written = f"{axes} = ({_fmt(x)}, {_fmt(y)})"
        if frame is not None:
            x, y = (float(c) for c in frame.to_local(x, y))
            written += f" (local ({x:.3f}, {y:.3f}))"
            if not max(abs(x), abs(y)) <= MAX_COORD:
                ctx.fail(path, _line(item), f"{written} is more than {_fmt(MAX_COORD)} m from "
                                            f"the local origin")
        if not terrain.contains(x, y):
            hole = getattr(terrain, "no_data", None)
            b = terrain.bounds
            if hole is not None and b[0] <= x <= b[1] and b[2] <= y <= b[3]:
                ctx.fail(path, _line(item), f"{written} is on a no-data cell of the map (the "
                                            f"raster has no height there): not ground")
            ctx.fail(
                path,
                _line(item),
                f"{written} is outside the "
                f"terrain ({_extent_text(terrain, spec, x, y)})",
            )
        h = float(terrain.height(x, y))
        if len(xyz) == 3 and abs(xyz[2] - h) > Z_TOLERANCE:
            ctx.fail(
                path,
                _line(item),
                f"z = {_fmt(xyz[2])} is not on the terrain (terrain height there is "
                f"{h:.3f} m); omit z to use the terrain height",
            )
        if out and math.hypot(x - out[-1].position[0], y - out[-1].position[1]) < 1e-6:
            ctx.fail(
                path,
                _line(item),
                f"(x, y) = ({_fmt(x)}, {_fmt(y)}) is the same as "
                f"waypoints[{i - 1}]; consecutive waypoints must differ",
            )
        pos = np.array([x, y, h], dtype=float)
        pos.setflags(write=False)
        out.append(Waypoint(position=pos, impact_angle=angle, label=label, line=_line(item)))
    return tuple(out)


def _extent_text(terrain: Terrain, spec: dict, x: float, y: float) -> str:
    """What the terrain covers, in the terms of its type, for an off-terrain message."""
    x_lo, x_hi, y_lo, y_hi = terrain.bounds
    box = f"x in [{_fmt(x_lo)}, {_fmt(x_hi)}], y in [{_fmt(y_lo)}, {_fmt(y_hi)}]"
    if spec.get("coordinates") == "map":
        e, n = spec["map"].to_map(np.array([x_lo, x_hi, x_hi, x_lo]),
                                  np.array([y_lo, y_lo, y_hi, y_hi]))
        return (f"the window read spans E in [{e.min():.2f}, {e.max():.2f}], N in "
                f"[{n.min():.2f}, {n.max():.2f}] of {spec['crs']}; widen terrain.window")
    if "map" in spec:
        box += "; widen terrain.window"
    if spec["type"] == "points":
        return f"the convex hull of the survey points, within {box}"
    if spec["type"] == "profile":
        ox, oy = spec["origin"]
        if "toward" in spec:
            h = math.atan2(spec["toward"][1] - oy, spec["toward"][0] - ox)
        else:
            h = spec["heading_deg"] * _DEG
        s = (x - ox) * math.cos(h) + (y - oy) * math.sin(h)
        w = -(x - ox) * math.sin(h) + (y - oy) * math.cos(h)
        st = spec["stations"]
        return (
            f"it is at s = {s:.3f} m along the section and {w:.3f} m off it; the profile "
            f"covers s in [{_fmt(st[0][0])}, {_fmt(st[-1][0])}] and "
            f"±{_fmt(spec['half_width'])} m"
        )
    return box


# --------------------------------------------------------------------------------------------
# The whole document
# --------------------------------------------------------------------------------------------


def _parse(text: str, source: str, base_dir: Path, path: Path | None, sha: str) -> Mission:
    root = _compose(text, source)
    if root is None:
        raise MissionError(
            f"{source}:1: the mission file is empty; expected a mapping with "
            f"name, gravity, terrain and waypoints"
        )
    _check_expansion(root, source)
    _check_tags(root, source)
    if not isinstance(root, MappingNode):
        raise MissionError(
            f"{source}:{_line(root)}: the top level must be a mapping (name: ..., "
            f"gravity: ..., terrain: ..., waypoints: ...), got {_describe(root)}"
        )
    ctx = _Ctx(source, base_dir)
    base = _mission(ctx, root, {})
    m = _mapping(ctx, root, "", _TOP_KEYS)
    variants: list[Variant] = []
    if (vnode := _value(m, "variants")) is not None:
        items = _sequence(ctx, vnode, "variants", "a list of {label: ..., <overrides>}")
        seen: dict[str, int] = {}
        cache = {id(_value(m, "terrain")): base["_terrain_cache"]}
        base_root = MappingNode(
            _MAP,
            [
                (k, v)
                for k, v in root.value
                if not (isinstance(k, ScalarNode) and k.value == "variants")
            ],
            root.start_mark,
            root.end_mark,
        )
        for i, item in enumerate(items):
            vp = f"variants[{i}]"
            ctx.note(vp, _line(item))
            vm = _mapping(ctx, item, vp, _VARIANT_KEYS, required=("label",))
            label = _string(ctx, vm["label"][1], f"{vp}.label")
            if label in seen:
                ctx.fail(
                    f"{vp}.label",
                    _line(vm["label"][1]),
                    f"duplicate label {label!r} (also variants[{seen[label]}])",
                )
            seen[label] = i
            overrides = MappingNode(
                _MAP,
                [(k, v) for k, v in item.value if k.value != "label"],
                item.start_mark,
                item.end_mark,
            )
            merged = _merge(ctx, base_root, overrides, vp, top=True)
            vctx = _Ctx(source, base_dir, prefix=f"{vp}.")
            fields = _mission(vctx, merged, cache)
            fields.pop("_terrain_cache")
            fields["dispersions"] = base["dispersions"]  # the mission's, for robust mode
            variants.append(
                Variant(
                    label,
                    Mission(
                        **fields,
                        variants=(),
                        source=path,
                        source_sha256=sha,
                        line_of=MappingProxyType(dict(vctx.line_of)),
                        source_name=source,
                        field_prefix=f"{vp}.",
                    ),
                )
            )
            for k, line in vctx.line_of.items():
                ctx.line_of[f"{vp}.{k}"] = line
            ctx.line_of[vp] = _line(item)
    base.pop("_terrain_cache")
    return Mission(
        **base,
        variants=tuple(variants),
        source=path,
        source_sha256=sha,
        line_of=MappingProxyType(dict(ctx.line_of)),
        source_name=source,
    )


def _mission(ctx: _Ctx, root: MappingNode, terrain_cache: dict) -> dict:
    """Validate one full mission mapping; return the Mission's fields (without variants)."""
    m = _mapping(
        ctx,
        root,
        "",
        _TOP_KEYS if not ctx.prefix else _TOP_KEYS[:-1],
        required=("name", "gravity", "terrain", "waypoints"),
    )
    name = _string(
        ctx,
        m["name"][1],
        "name",
        pattern=_NAME_RE,
        allowed_text="a name of letters, digits, '.', '_' or '-' (at most 100)",
    )
    description = (
        _string(ctx, v, "description") if (v := _value(m, "description")) is not None else None
    )
    seed = _integer(ctx, v, "seed", lo=0) if (v := _value(m, "seed")) is not None else None
    if (v := _value(m, "hopmission")) is not None and _integer(ctx, v, "hopmission") != 1:
        ctx.fail("hopmission", _line(v), f"the mission-format version must be 1, got {v.value}")
    gravity = _gravity(ctx, m["gravity"][1])
    tnode = m["terrain"][1]
    wnode = m["waypoints"][1]
    entry = terrain_cache.get(id(tnode))
    if entry is not None and entry[3] not in (None, id(wnode)):
        entry = None  # a window taken from other waypoints
    if entry is not None:
        terrain, spec, sub_lines, wp = entry
        ctx.line_of.update(sub_lines)
    else:
        before = set(ctx.line_of)
        terrain, spec = _terrain(ctx, tnode, wnode)
        sub_lines = {k: v for k, v in ctx.line_of.items() if k not in before}
        wp = id(wnode) if "window_margin" in spec else None
    robot = _section(ctx, m, "robot", RobotConfig())
    guidance = _section(ctx, m, "guidance", GuidanceConfig())
    bounce = _section(ctx, m, "bounce", BounceConfig())
    if bounce.model == "mujoco":
        from . import mujoco_engine

        if not mujoco_engine.available():
            ctx.fail("bounce.model", ctx.line_of.get("bounce.model", _line(root)),
                     "mujoco needs the MuJoCo extra: pip install 'hopmission[mujoco]'")
    planner = _section(ctx, m, "planner", PlannerConfig())
    waypoints = _waypoints(ctx, m["waypoints"][1], terrain, spec)
    expect = _section(ctx, m, "expect")
    dispersions = None
    if not ctx.prefix and _value(m, "dispersions") is not None:
        dispersions = _section(ctx, m, "dispersions")
    navigation = _section(ctx, m, "navigation")
    if planner.objective == "robust" and planner.aim != "compensate":
        # the robust objective is what the pinpoint search minimises: aimed at the waypoint
        # there is no search, and the hop would silently be flown nominal
        ctx.fail("planner.objective", ctx.line_of.get("planner.objective", _line(root)),
                 "robust needs planner.aim: compensate (the robust objective is the pinpoint "
                 "search's; with aim: waypoint only the impact angle is chosen, on the "
                 "predicted drift)")
    if planner.replan and planner.aim != "compensate":
        ctx.fail("planner.replan", ctx.line_of.get("planner.replan", _line(root)),
                 "true needs planner.aim: compensate (with aim: waypoint the aim is the "
                 "waypoint and γ_f is the nominal one: there is nothing to re-decide)")
    if planner.max_corrections > 0 and planner.tolerance is None and planner.aim != "compensate" \
            and (expect is None or expect.max_final_error is None):
        ctx.fail("planner.max_corrections",
                 ctx.line_of.get("planner.max_corrections", _line(root)),
                 "needs a distance to correct to: set planner.tolerance (m), or "
                 "expect: max_final_error, or planner.aim: compensate")
    if planner.approach == "auto" and planner.aim != "compensate":
        ctx.fail("planner.approach", ctx.line_of.get("planner.approach", _line(root)),
                 "auto needs planner.aim: compensate")
    return dict(
        name=name,
        gravity=gravity,
        terrain=terrain,
        terrain_spec=spec,
        robot=robot,
        guidance=guidance,
        bounce=bounce,
        planner=planner,
        waypoints=waypoints,
        expect=expect,
        description=description,
        seed=seed,
        dispersions=dispersions,
        navigation=navigation,
        _terrain_cache=(terrain, spec, sub_lines, wp),
    )


def _merge(ctx: _Ctx, base: MappingNode, over: MappingNode, path: str, top=False) -> MappingNode:
    """Deep-merge two mapping nodes: mappings key by key, everything else replaces.

    At the top level a ``terrain`` override that names a ``type`` replaces the terrain as a
    whole. Keys of ``over`` are checked for duplicates here (the merged mapping cannot show
    them any more); unknown keys are left for the validation of the merged mission.
    """
    pairs = list(base.value)
    index = {k.value: i for i, (k, _) in enumerate(pairs) if isinstance(k, ScalarNode)}
    seen: dict[str, int] = {}
    for knode, vnode in over.value:
        if not isinstance(knode, ScalarNode):
            ctx.fail(path, _line(knode), f"keys must be plain names, got {_describe(knode)}")
        key = knode.value
        sub = f"{path}.{key}"
        if key in seen:
            ctx.fail(sub, _line(knode), f"duplicate key (first on line {seen[key]})")
        seen[key] = _line(knode)
        if key not in index:
            index[key] = len(pairs)
            pairs.append((knode, vnode))
            continue
        bv = pairs[index[key]][1]
        replace_whole = (
            top
            and key == "terrain"
            and isinstance(vnode, MappingNode)
            and any(isinstance(k, ScalarNode) and k.value == "type" for k, _ in vnode.value)
        )
        if isinstance(bv, MappingNode) and isinstance(vnode, MappingNode) and not replace_whole:
            pairs[index[key]] = (knode, _merge(ctx, bv, vnode, sub))
        else:
            pairs[index[key]] = (knode, vnode)
    return MappingNode(base.tag, pairs, base.start_mark, base.end_mark, base.flow_style)
