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
  range, choices), the dataclass field it sets and its meaning. ``terrain`` is read from the
  declaration of its kind (``mission_keys`` of the registered
  :class:`~hopmission.planner.world.terrain.Terrain` kinds), in the same vocabulary
  (:mod:`hopmission.planner.fields`). The JSON Schema (:mod:`hopmission.planner.io.schema`) and
  docs/missions.md's key tables are generated from these declarations.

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
from collections.abc import Mapping
from dataclasses import dataclass, field, make_dataclass
from functools import cached_property
from pathlib import Path
from types import MappingProxyType

import numpy as np
import yaml
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from hopmission.guidance.flight import TIME_TO_GO_MODES
from hopmission.guidance.navigation.settings import (
    AltimeterModel,
    BeaconModel,
    ImuModel,
    NavSettings,
    ThrusterModel,
)

from .errors import MissionError
from .expect import THRESHOLDS
from .fields import COORD as _COORD
from .fields import DEG as _DEG
from .fields import MAP as _MAP
from .fields import MAX_COORD, Reader
from .fields import MERGE as _MERGE
from .fields import PLAIN_TAGS as _PLAIN_TAGS
from .fields import SEQ as _SEQ
from .fields import TAG as _T
from .fields import Ctx as _Ctx
from .fields import Key as _Key
from .fields import Range as _Range
from .fields import Section as _Section
from .fields import boolean as _bool
from .fields import choice as _choice
from .fields import deg as _deg
from .fields import deg_pair as _deg_pair
from .fields import describe as _describe
from .fields import doc_range as _doc_range
from .fields import fmt as _fmt
from .fields import int_in as _int
from .fields import integer as _integer
from .fields import is_null as _is_null
from .fields import lookup_line as _lookup_line
from .fields import mapping as _mapping
from .fields import node_line as _line
from .fields import num as _num
from .fields import number as _number
from .fields import one_line as _one_line
from .fields import one_of as _one_of
from .fields import range_schema as _range_schema
from .fields import replaced as _replaced
from .fields import sequence as _sequence
from .fields import string as _string
from .fields import sub as _sub
from .fields import text as _text
from .fields import value_of as _value
from .fields import vector as _vector
from .fields import with_schema as _schema
from .fields import word_or_deg as _word_or_deg
from .fields import word_or_num as _word_or_num
from .world.body import SHAPES as BODY_SHAPES
from .world.body import Body
from .world.bounce import MODELS as BOUNCE_MODELS
from .world.bounce import BounceSettings
from .world.contact import SLIP_REBOUND, TANGENTIAL_RESTITUTION
from .world.terrain import Terrain, mission_kinds
from .world.terrain.heightmap import CELL_SIZE_RANGE, MAX_MAP_COORD, Z_SCALE_RANGE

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
    "TOP_LEVEL",
    "Variant",
    "WAYPOINT_KEYS",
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
#: Largest speed in a mission (m/s): launch speeds, the speed limit, the stop speed.
MAX_SPEED = 1e3
#: Largest lateral acceleration of the thruster (m/s²).
MAX_ACCEL = 1e3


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
    deviations (see :mod:`hopmission.planner.execute.campaign`).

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
        map raised by one draw of it (see :mod:`hopmission.planner.execute.campaign`).
    friction : float
        σ of the ground's friction coefficient, per hop (the result is kept >= 0; the
        ``impulse`` bounce model).
    touchdown_tilt : float
        σ of the robot's attitude at touchdown about each horizontal axis of the hop, along
        and across it (rad): the face-first attitude turned by it, per hop (the ``mujoco``
        bounce model's box).
    """

    launch_angle: float = 0.0
    launch_heading: float = 0.0
    launch_speed: float = 0.0
    restitution: float = 0.0
    start_position: float = 0.0
    thrust_scale: float = 0.0
    terrain_height: float = 0.0
    friction: float = 0.0
    touchdown_tilt: float = 0.0

    @property
    def zero(self):
        """All standard deviations are zero."""
        return not any((self.launch_angle, self.launch_heading, self.launch_speed,
                        self.restitution, self.start_position, self.thrust_scale,
                        self.terrain_height, self.friction, self.touchdown_tilt))


@dataclass(frozen=True)
class RobotConfig:
    """The robot and its launch.

    The ranges of these fields in a mission file (in its units) are in the ``robot`` table of
    :data:`SECTIONS`, which docs/missions.md shows.

    Attributes
    ----------
    launch_angle : float
        Launch flight-path angle γ_i (rad).
    launch_speed : {"ballistic", "seed"} or float
        ``"ballistic"``: the exact speed of the unguided arc through the aim point;
        ``"seed"``: the paper's section-5 formula; or a fixed speed (m/s).
    max_lateral_accel : float or None
        Saturation of the thruster's lateral acceleration (m/s²).
    thruster_elevation : tuple of float or None
        Cable-actuation range (θ_min, θ_max) of the thruster elevation (rad), section 4.1.
    max_launch_speed : float or None
        Hops needing a faster launch are routed via intermediate sites (m/s).
    launch_dispersion : Dispersion or None
        Launch errors that :func:`hopmission.planner.execute.run.run_mission` samples (re-planning
        every hop from where it settled), or None for a perfect launch. Python only: a
        mission file gives its errors in ``dispersions:`` (the ``robot.launch_dispersion`` key
        is refused, naming it).
    shape : {"sphere", "box"}
        The contact body of the ``impulse`` and ``mujoco`` bounce models: a sphere, or a cube
        (MuJoCo only; the impulse model treats every body as round).
    radius : float
        Sphere radius or half the cube's side (m).
    inertia : {"solid", "locked"} or float
        Moment of inertia about the centre over ``m r²``: ``"solid"`` (2/5 for a sphere, 2/3
        for a cube), ``"locked"`` (the body slides but does not rotate), or a number.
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
        """The contact body (:class:`~hopmission.planner.world.body.Body`) of ``shape``, ``radius``
        and ``inertia``."""
        k = self.inertia
        k = None if k == "locked" else (BODY_SHAPES[self.shape] if k == "solid" else k)
        return Body(self.shape, self.radius, k)


@dataclass(frozen=True)
class GuidanceConfig:
    """GENEX settings.

    The ranges of these fields in a mission file (in its units) are in the ``guidance`` table of
    :data:`SECTIONS`, which docs/missions.md shows.

    Attributes
    ----------
    order : int
        Order n of the GENEX cost (section 3).
    time_to_go : {"planned", "min_effort", "range"}
        Time-to-go estimator (see :mod:`hopmission.guidance.time_to_go`).
    """

    order: int = 0
    time_to_go: str = "planned"


@dataclass(frozen=True)
class BounceConfig:
    """After-landing bounce chain.

    The ranges of these fields in a mission file (in its units) are in the ``bounce`` table of
    :data:`SECTIONS`, which docs/missions.md shows.

    Attributes
    ----------
    model : {"specular", "seed", "impulse", "mujoco"}
        ``"specular"``: reflect about the patch normal, speed × μ; ``"seed"``: the paper's
        section 2.1 rule (equal on flat ground); ``"impulse"``: rigid-body impacts with
        Coulomb friction and spin, then a roll-out to rest
        (:mod:`hopmission.planner.world.contact`);
        ``"mujoco"``: the MuJoCo contact engine (the ``mujoco`` extra).
    stop_speed : float
        The robot settles when an impact leaves it slower than this (m/s).
    max_bounces : int
        Cap on the number of bounces.
    friction : float
        Coulomb friction coefficient of the ground (``impulse``, ``mujoco``).
    rolling_resistance : float
        Rolling-resistance torque over ``radius × normal force`` (``impulse``, ``mujoco``).
    tangential_restitution : float
        ``impulse``: the slip after a sticking impact over the slip before, negated (0 a
        rigid stick; the default is fitted to MuJoCo).
    slip_rebound : float
        ``impulse``: normal speed gained at an impact per m/s of the contact point's slip (0 a
        rigid body; the default is fitted to MuJoCo).
    """

    model: str = "specular"
    stop_speed: float = 1.0
    max_bounces: int = 50
    friction: float = 0.5
    rolling_resistance: float = 0.2
    tangential_restitution: float = TANGENTIAL_RESTITUTION
    slip_rebound: float = SLIP_REBOUND


@dataclass(frozen=True)
class PlannerConfig:
    """Choice of impact angle, aim point and routing.

    The ranges of these fields in a mission file (in its units) are in the ``planner`` table of
    :data:`SECTIONS`, which docs/missions.md shows.

    Attributes
    ----------
    impact_angle : "auto" or float
        ``"auto"`` (chosen per hop from predicted drift) or a fixed γ_f (rad).
    impact_angle_range : tuple of float
        Range (lo, hi) searched by ``auto`` (rad), lo < hi.
    candidates : int
        Number of evenly spaced γ_f over ``impact_angle_range`` whose planned effort is the
        recording's effort curve (with ``auto``). It does not set the angles ``auto``
        scans; only without an unguided arc (a fixed launch speed) it centres the tie-break
        between angles of equal drift on the cheapest of them.
    aim : {"waypoint", "compensate"}
        Aim at the waypoint, or aim so that the settle point is the waypoint.
    max_landing_slope : float
        Patches steeper than this are not landing sites (rad).
    routing : {"auto", "off"}
        Route around hops that cannot be flown directly, or not.
    objective : {"nominal", "robust"} or None
        What the pinpoint search (``aim: compensate``) minimises: the nominal predicted final
        error, or its ``risk_quantile`` over the mission's ``dispersions``. None (the file
        does not say): ``robust`` when the mission has dispersions, else ``nominal``.
    risk_quantile : float
        The quantile robust mode minimises.
    approach : {"direct", "auto"}
        Fly straight to every waypoint, or (robust mode) reach a waypoint whose direct hop
        would settle widely through a via site a short hop away, on the side its patch falls
        toward (:mod:`hopmission.planner.decide.approach`).
    tolerance : float or None
        A waypoint is reached when the robot rests within this distance of it (m); a plan
        that does not rest there says so (:mod:`hopmission.planner.reach`). None: the
        mission's ``expect: max_final_error``, else :data:`hopmission.planner.reach.TOLERANCE`
        with ``aim: compensate`` (with ``aim: waypoint``, no rest point is asked for).
    replan : bool
        Re-decide every hop from where the robot believes it rests, in every campaign run
        (:mod:`hopmission.planner.decide.policy`); ``plan`` always decides from there. Default
        False: every campaign run flies the nominal plan's aims.
    max_corrections : int
        Extra hops toward a waypoint the robot rests farther than ``tolerance`` from, per
        waypoint (default 0); a correction is a hop of its own kind (``correction``).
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
    terrain : hopmission.planner.world.terrain.Terrain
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
        (:class:`~hopmission.planner.world.bounce.BounceSettings`, validated once per mission)."""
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
# Sections
# --------------------------------------------------------------------------------------------

# A section (robot:, guidance:, ...) is a table of its keys: YAML key → reader → field of the
# section's dataclass. A reader is ``read(ctx, value_node, field_path) -> value``; the keys are
# read in the table's order (the first bad one is reported) and listed in that order in the
# "unknown key" message. Adding a key is one row.

#: Choices of ``guidance.time_to_go`` (the time-to-go estimators of the guidance laws).
TIME_TO_GO_CHOICES = TIME_TO_GO_MODES
#: Choices of ``bounce.model`` (the impact rules of the bounce chain).
BOUNCE_MODEL_CHOICES = BOUNCE_MODELS


_NAV_IMU = _Section(ImuModel, (
    _Key("rate", _num(lo=0, hi=10000, lo_open=True),
        doc="Hz, also the guidance loop's"),
    _Key("accel_noise", _num(lo=0),
        doc='m/s/√s, velocity random walk'),
    _Key("accel_bias", _num(lo=0),
        doc='m/s², 1σ at power-on'),
    _Key("accel_bias_walk", _num(lo=0),
        doc='m/s²/√s'),
    _Key("gyro_noise_deg", _deg(lo=0), "gyro_noise",
        doc="deg/√s, angle random walk (the attitude error's random walk)"),
    _Key("gyro_bias_deg", _deg(lo=0), "gyro_bias",
        doc="deg/s, 1σ (the attitude error's drift)"),
    _Key("gyro_bias_walk_deg", _deg(lo=0), "gyro_bias_walk",
        doc='deg/s/√s'),
))
_NAV_THRUSTER = _Section(ThrusterModel, (
    _Key("attitude_error_deg", _deg(lo=0, hi=30), "attitude_error",
        doc='degrees, 1σ per axis of the attitude knowledge error at the first launch'),
    _Key("slew_rate_deg", _deg(lo=0, lo_open=True), "slew_rate",
        doc='deg/s, how fast the thrust direction turns'),
    _Key("max_accel", _num(lo=0, lo_open=True),
        doc="m/s², the thruster's largest acceleration"),
))
_NAV_BEACON = _Section(BeaconModel, (
    _Key("position", _schema(
        lambda ctx, v, p: tuple(_vector(ctx, v, p, (3,), "a list [x, y, z]")),
        {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
        "`[x, y, z]`"), required=True,
        doc="m, the beacon's position"),
    _Key("rate", _num(lo=0, lo_open=True),
        doc='Hz, fixes in flight'),
    _Key("range_noise", _num(lo=0, lo_open=True),
        doc='m, 1σ of a range'),
    _Key("bearing_noise_deg", _deg(lo=0, hi=90, lo_open=True), "bearing_noise",
        doc='degrees, 1σ of the azimuth and of the elevation'),
    _Key("rest_fixes", _int(lo=0, hi=10000),
        doc='fixes at rest after each settle'),
))
_NAV_ALTIMETER = _Section(AltimeterModel, (
    _Key("rate", _num(lo=0, lo_open=True),
        doc='Hz'),
    _Key("noise", _num(lo=0, lo_open=True),
        doc='m, 1σ of a height above the ground below'),
))


SECTIONS: dict[str, _Section] = {
    "robot": _Section(RobotConfig, (
        _Key("launch_angle_deg", _deg(lo=0, hi=90, lo_open=True, hi_open=True), "launch_angle",
            doc='degrees, launch flight-path angle γ_i'),
        _Key("launch_speed",
             _word_or_num(("ballistic", "seed"), lo=0, lo_open=True, hi=MAX_SPEED),
            doc=('`ballistic`: the exact speed for the unguided arc to reach the aim point; '
                 "`seed`: the paper's V = sqrt(d g cos²β / (2 cos γ_i sin γ_i)); a number: m/s")),
        _Key("max_lateral_accel", _num(lo=0, lo_open=True, hi=MAX_ACCEL),
            doc='m/s², saturation of the thruster'),
        _Key("thruster_elevation_deg",
             _deg_pair("a list [θ_min, θ_max] of degrees", ("θ_min", "θ_max"), lo=-180, hi=180),
             "thruster_elevation",
            doc='degrees, cable-actuation range (section 4.1)'),
        _Key("max_launch_speed", _num(lo=0, lo_open=True, hi=MAX_SPEED),
            doc='m/s; a hop needing more is routed via intermediate sites'),
        _Key("shape", _one_of(tuple(BODY_SHAPES)),
            doc=('the contact body of the `impulse` and `mujoco` bounce models: a sphere, or a'
                 ' cube (MuJoCo only; the impulse model treats every body as round, with its '
                 'inertia)')),
        _Key("radius", _num(lo=0, lo_open=True, hi=10),
            doc=("m, sphere radius or half the cube's side (MuJoCo's geometry; the impulse "
                 'model does not depend on it)')),
        _Key("inertia", _word_or_num(("solid", "locked"), lo=0, lo_open=True, hi=10),
            doc=('moment of inertia about the centre over m r²: `solid` is 2/5 for a sphere, '
                 '2/3 for a cube; `locked`: the body slides but does not rotate')),
        # the one vocabulary of launch errors in a file is dispersions:
        _Key("launch_dispersion", _replaced(
            "replaced: launch errors must be given in the top-level dispersions: "
            "(launch_angle_deg, launch_heading_deg, launch_speed in m/s; `hopmission plan "
            "--seed N` flies one dispersed run, `hopmission montecarlo` many)"),
            doc=('replaced by the top-level `dispersions:` (`launch_angle_deg`, '
                 '`launch_heading_deg`, `launch_speed` in m/s): one vocabulary for launch '
                 'errors; `plan --seed N` flies one dispersed run, `montecarlo` many'),
            default='—'),
    )),
    "guidance": _Section(GuidanceConfig, (
        _Key("order", _int(lo=0, hi=6),
            doc='n of the GENEX cost, gains K1 = (n+2)(n+3), K2 = −(n+1)(n+2)'),
        _Key("time_to_go", _one_of(TIME_TO_GO_CHOICES),
            doc='estimate of the time to go T (see `guidance/time_to_go.py`)'),
    )),
    "bounce": _Section(BounceConfig, (
        _Key("model", _one_of(BOUNCE_MODEL_CHOICES),
            doc=("`specular`: reflect about the patch normal, speed × μ; `seed`: the paper's "
                 'section-2.1 rule (bounce angle = impact angle with the sign changed, ± the '
                 'slope); equal on flat ground. `impulse`: rigid-body impacts with Coulomb '
                 'friction and spin, then a slide or roll to rest (`docs/bounce.md`); '
                 '`mujoco`: every chain simulated by MuJoCo (slow: for checking, see `plan '
                 '--verify mujoco`)'),
            note='`mujoco` needs the `mujoco` extra'),
        _Key("stop_speed", _num(lo=1e-3, hi=MAX_SPEED),
            doc='m/s; the robot settles when an impact leaves it slower'),
        _Key("max_bounces", _int(lo=0, hi=1000),
            doc=('at most this many bounces per chain (a chain on μ = 1 never settles; the '
                 'bound keeps it finite)')),
        _Key("friction", _num(lo=0, hi=5),
            doc='Coulomb coefficient of the ground (`impulse`, `mujoco`)'),
        _Key("rolling_resistance", _num(lo=0, hi=5),
            doc=('rolling-resistance torque over radius × normal force (`impulse`, `mujoco`; '
                 "MuJoCo's rolling friction is this × `robot.radius`); a rolling solid sphere "
                 'decelerates by about this × g / 1.4 (a little less: it shares one limit with '
                 'the friction, `docs/bounce.md`)')),
        _Key("tangential_restitution", _num(lo=-1, hi=1),
            doc=("`impulse`: the contact point's slip after a sticking impact is −this × the "
                 "slip before (Cross's convention: −1 frictionless, 0 a rigid stick); the "
                 "default is fitted to MuJoCo's oblique impacts (`docs/bounce.md`)")),
        _Key("slip_rebound", _num(lo=0, hi=1),
            doc=("`impulse`: an impact whose contact point arrives slipping at u m/s leaves with "
                 "this × u more normal speed (a soft contact's rebound from slip; 0 a rigid "
                 "body); the default is fitted to MuJoCo's oblique impacts (`docs/bounce.md`)")),
    )),
    "planner": _Section(PlannerConfig, (
        _Key("impact_angle_deg", _word_or_deg(("auto",), lo=-90, hi=0, hi_open=True),
             "impact_angle",
            doc='degrees; `auto`: chosen per hop from the predicted drift'),
        _Key("impact_angle_range_deg",
             _deg_pair("a list [lo, hi] of degrees in [-90, 0)", ("lo", "hi"), lo=-90, hi=0,
                       hi_open=True),
             "impact_angle_range",
            doc='degrees, the range `auto` searches'),
        _Key("candidates", _int(lo=2, hi=1000),
            doc=('with `impact_angle_deg: auto`, the number of evenly spaced γ_f over '
                 "`impact_angle_range_deg` whose planned effort is drawn as the recording's "
                 'effort curve (the drift curve beside it is the scan itself). It does not set'
                 ' the angles `auto` tries (every whole degree of the range, then finer steps '
                 'around the best, see the README\'s "Choosing γ_f"); only with a fixed-speed '
                 'launch (no unguided arc) does it enter the choice: angles of equal drift are'
                 ' then split around the cheapest of these points')),
        _Key("aim", _one_of(("waypoint", "compensate")),
            doc=('`compensate`: choose the aim and γ_f together so that the robot comes to '
                 'rest on the waypoint (the pinpoint search)')),
        _Key("max_landing_slope_deg", _deg(lo=0, hi=90, lo_open=True, hi_open=True),
             "max_landing_slope",
            doc='degrees; steeper patches are not landing sites'),
        _Key("routing", _one_of(("auto", "off")),
            doc=('`auto`: route around hops that cannot be flown directly. (`off` unquoted is '
                 'fine.)')),
        _Key("objective", _one_of(("nominal", "robust")),
            doc=('what the pinpoint search minimises: the predicted final error, or its '
                 '`risk_quantile` over the dispersions (launch speed, restitution, and where '
                 'each dispersed run starts), among pairs whose nominal error is at most 0.25 '
                 'm'),
            default='`robust` with `dispersions:`, else `nominal`',
            note=('`robust` needs `aim: compensate` (refused with `aim: waypoint`, where no '
                  'pair is searched)')),
        _Key("risk_quantile", _num(lo=0, hi=1, lo_open=True, hi_open=True),
            doc='the quantile robust mode minimises'),
        _Key("approach", _one_of(("direct", "auto")),
            doc=('`auto`: a waypoint whose direct hop predicts a quantile above 0.5 m is '
                 'reached through a via site a quarter (then 0.4) of the hop away, on the side'
                 ' its patch falls toward, when that at least halves the predicted quantile '
                 "and none of the last hop's 400 flown outcomes fails to land "
                 '(`hopmission.planner.decide.approach`); with the nominal objective, a waypoint '
                 'whose direct hop predicts a final error beyond the tolerance, when the via '
                 'site at least halves it; the via hop is an intermediate hop'),
            note='`auto` needs `aim: compensate`'),
        _Key("tolerance", _num(lo=0, lo_open=True, hi=1000),
            doc=('m; a waypoint is reached when the robot rests within this distance; a '
                 'waypoint the plan does not reach within it gets a warning line on stderr '
                 'naming it, its line, the predicted and flown errors and why '
                 "(`hopmission.planner.reach`), also in the JSON summary's `warnings`"),
            default=('`expect: max_final_error`, else 0.3 with `aim: compensate` (with `aim: '
                     'waypoint`: none, no rest point asked for)')),
        _Key("replan", _bool,
            doc=('re-decide every hop of every campaign run from where the robot believes it '
                 'rests (its navigation estimate with `navigation:`, else the truth): the aim '
                 "moved so that the settle point predicted from the run's own start falls "
                 "where the nominal choice's did (`hopmission.planner.decide.policy`); `plan` "
                 'always decides from where the robot rests'),
            note='`true` needs `aim: compensate`'),
        _Key("max_corrections", _int(lo=0, hi=20),
            doc=('per waypoint: while the robot believes it rests farther than `tolerance` '
                 'from the waypoint, it hops toward it again, at most this many times; each is'
                 ' a hop of kind `correction` (chosen by the pinpoint search with the nominal '
                 'objective, whatever `aim` says), in `plan` and in every campaign run'),
            note=('needs a tolerance (`tolerance`, `expect: max_final_error` or `aim: '
                  'compensate`)')),
    )),
    "expect": _Section(Expect, tuple(
        _Key(t.key, _int(lo=0) if t.integer else _num(lo=0), doc=t.doc) for t in THRESHOLDS
    )),
    "dispersions": _Section(Dispersions, (
        _Key("launch_angle_deg", _deg(lo=0, hi=30), "launch_angle",
            doc='degrees, launch elevation error, every hop'),
        _Key("launch_heading_deg", _deg(lo=0, hi=30), "launch_heading",
            doc='degrees, launch heading error, every hop'),
        _Key("launch_speed", _num(lo=0, hi=100),
            doc=('m/s, launch speed error, every hop (the speed kept >= 1 % of the planned '
                 'one)')),
        _Key("restitution", _num(lo=0, hi=0.5),
            doc="added to μ of every patch in the hop's bounce chain, clipped to [0, 1]"),
        _Key("start_position", _num(lo=0, hi=100),
            doc=('m, each horizontal coordinate of the first start (height back on the '
                 'terrain)')),
        _Key("thrust_scale", _num(lo=0, hi=0.25),
            doc=('fraction: the thruster delivers (1 + ε) × the command (kept >= 0.05), every '
                 'hop')),
        _Key("terrain_height", _num(lo=0, hi=100),
            doc=("m, the elevation map's error: the true ground around each hop's landing is "
                 "the map raised by ε (one draw per hop), blended from the previous hop's ε "
                 'over the first half of the hop')),
        _Key("friction", _num(lo=0, hi=2),
            doc=("added to `bounce.friction` in the hop's bounce chain (kept >= 0; the "
                 "`impulse` model), every hop; in the robust objective's outcomes too")),
        _Key("touchdown_tilt_deg", _deg(lo=0, hi=45), "touchdown_tilt",
            doc=("degrees, the robot's attitude at touchdown turned from face-first about "
                 "each horizontal axis of the hop (along it and across it), every hop; in "
                 "the robust objective's outcomes too"),
            note="needs `bounce.model: mujoco` and `robot.shape: box`"),
    )),
    "navigation": _Section(NavSettings, (
        _Key("imu", _sub(_NAV_IMU),
            doc="the inertial measurement unit; its rate is also the guidance loop's",
            default="100 Hz, no errors"),
        _Key("thruster", _sub(_NAV_THRUSTER),
            doc="how the thrust is realised: attitude knowledge, slew rate, largest acceleration",
            default="no errors"),
        _Key("beacon", _sub(_NAV_BEACON),
            doc="range, azimuth and elevation fixes to a known point"),
        _Key("altimeter", _sub(_NAV_ALTIMETER),
            doc="fixes of the height above the ground below"),
        _Key("position_sigma", _num(lo=0),
            doc='m, 1σ of the first start'),
        _Key("launch_velocity_sigma", _num(lo=0),
            doc='m/s, 1σ of the measured launch velocity'),
        _Key("guidance_rate", _num(lo=0, hi=10000, lo_open=True),
            doc=("Hz: the law's command is held between its samples (a whole number of IMU "
                 'samples)'),
            default='the IMU rate'),
    )),
}
"""The mapping sections of a mission file: name → keys → reader → dataclass field."""


# ---- the top level and the waypoints ----------------------------------------------------------

_NAME_RE = r"[A-Za-z0-9._-]{1,100}"


def _read_name(ctx, v, p) -> str:
    return _string(ctx, v, p, pattern=_NAME_RE,
                   allowed_text="a name of letters, digits, '.', '_' or '-' (at most 100)")


def _read_version(ctx, v, p) -> int:
    if _integer(ctx, v, p) != 1:
        ctx.fail(p, _line(v), f"the mission-format version must be 1, got {v.value}")
    return 1


def _gravity(ctx: _Ctx, node: Node, path: str = "gravity") -> float:
    if isinstance(node, MappingNode):
        m = _mapping(ctx, node, path, ("earth_fraction",), required=("earth_fraction",))
        lo, hi = EARTH_FRACTION_RANGE
        f = _number(ctx, m["earth_fraction"][1], f"{path}.earth_fraction", _Range(lo, hi))
        return EARTH_GRAVITY * f
    lo, hi = GRAVITY_RANGE
    return _number(ctx, node, path, _Range(lo, hi), alt="{earth_fraction: f} or ")


def _elsewhere(type: str, allowed: str = "") -> Reader:
    """The table entry of a key read by code of its own (terrain, waypoints, variants)."""

    def read(ctx, v, p):
        raise TypeError(f"{p} is read by its own code")

    return _schema(read, {}, type, allowed)


_schema(_read_name, {"type": "string", "pattern": f"^{_NAME_RE}$"}, "string",
        "`[A-Za-z0-9._-]`, 1–100 characters")
_schema(_read_version, {"const": 1}, "integer", "`1`")
_schema(_gravity, {"anyOf": [
    _range_schema("number", *GRAVITY_RANGE),
    {"type": "object", "required": ["earth_fraction"], "additionalProperties": False,
     "properties": {"earth_fraction": _range_schema("number", *EARTH_FRACTION_RANGE)}}]},
    "number, or `{earth_fraction: f}`",
    f"{_doc_range(*GRAVITY_RANGE)}; `f` in {_doc_range(*EARTH_FRACTION_RANGE)}")

_SEE_BELOW = "see below"

#: The top-level keys, in reading order, each with whether a variant may override it.
TOP_LEVEL: tuple[tuple[_Key, bool], ...] = (
    (_Key("name", _read_name, required=True, doc="used in output file names"), False),
    (_Key("description", _text, doc="free text"), False),
    (_Key("hopmission", _read_version,
          doc="the mission-format version; a line `hopmission: 1` near the top also marks the "
              "file for the pytest plugin (`docs/scenarios.md`); any other value is an error"),
     False),
    (_Key("seed", _int(lo=0),
          doc="the default campaign seed of `montecarlo` (the CLI's `--seed` is the other "
              "source)"), False),
    (_Key("gravity", _gravity, required=True,
          doc=f"m/s² (small bodies to super-Earths); `earth_fraction` means `f × "
              f"{_fmt(EARTH_GRAVITY)}` (g_e of the paper)"), True),
    (_Key("terrain", _elsewhere("mapping", _SEE_BELOW), required=True, doc="the ground"), True),
    *((_Key(s, _sub(SECTIONS[s]), default="all defaults", note=_SEE_BELOW), True)
      for s in ("robot", "guidance", "bounce", "planner")),
    (_Key("waypoints", _elsewhere("list", "at least 2"), required=True,
          doc="the first is the start"), True),
    (_Key("expect", _sub(SECTIONS["expect"]), note=_SEE_BELOW,
          doc="thresholds checked on the planned mission (and per run by `montecarlo`)"), True),
    (_Key("dispersions", _sub(SECTIONS["dispersions"]), note=_SEE_BELOW,
          doc="errors of a `montecarlo` campaign, replayed one run at a time by `plan --seed` "
              "(not in a variant)"), False),
    (_Key("navigation", _sub(SECTIONS["navigation"]), note=_SEE_BELOW,
          doc="fly every hop on the robot's estimated state (IMU, thruster attitude, beacon, "
              "altimeter, estimator); absent: the true state is flown"), True),
    (_Key("variants", _elsewhere("list", _SEE_BELOW),
          doc="labelled variants of the mission (extension)"), False),
)
_TOP = {k.key: k for k, _ in TOP_LEVEL}
_TOP_KEYS = tuple(_TOP)
_VARIANT_KEYS = ("label",) + tuple(k.key for k, in_variant in TOP_LEVEL if in_variant)

#: The keys of a waypoint written as a mapping (``{at: [x, y], ...}``).
WAYPOINT_KEYS = (
    _Key("at", _schema(lambda ctx, v, p: _vector(ctx, v, p, (2, 3), "[x, y] or [x, y, z]",
                                                 **_COORD),
                       # the schema cannot tell a map frame: the widest range
                       {"type": "array",
                        "items": _range_schema("number", -MAX_MAP_COORD, MAX_MAP_COORD),
                        "minItems": 2, "maxItems": 3}, "`[x, y]` or `[x, y, z]`",
                       _doc_range(**_COORD)),
         required=True,
         note="on the terrain; with `terrain.coordinates: map`, map coordinates (easting and "
              f"northing of the raster's CRS) within {_doc_range(-MAX_MAP_COORD, MAX_MAP_COORD)}",
         doc="m; z defaults to the terrain height"),
    _Key("impact_angle_deg", _deg(lo=-90, hi=0, hi_open=True), default="planner's",
         note="not on `waypoints[0]`",
         doc="degrees; γ_f of the hop that ARRIVES at this waypoint, overriding "
             "`planner.impact_angle_deg`"),
    _Key("label", _text, doc="free text"),
)
_WAYPOINT = {k.key: k for k in WAYPOINT_KEYS}


def _section(ctx: _Ctx, m: dict, name: str, default=None):
    """The dataclass of section ``name`` of the top-level mapping ``m``, or ``default``."""
    node = _value(m, name)
    return default if node is None else SECTIONS[name].read(ctx, node, name)


# ---- terrain -------------------------------------------------------------------------------


def _terrain(ctx: _Ctx, node: Node, waypoints: Node | None = None) -> tuple[Terrain, dict]:
    """The terrain of its kind's declaration (``mission_keys`` of the registered kinds,
    :mod:`hopmission.planner.world.terrain`): ``(terrain, spec)``."""
    p = "terrain"
    kinds = mission_kinds()
    if not isinstance(node, MappingNode):
        ctx.fail(p, _line(node),
                 f"must be a mapping with a type ({', '.join(kinds)}), got {_describe(node)}")
    raw = {k.value: (k, v) for k, v in node.value if isinstance(k, ScalarNode)}
    if "type" not in raw or _is_null(raw["type"][1]):
        ctx.fail(f"{p}.type", ctx.line_of.get(p, _line(node)),
                 f"is required: one of {', '.join(kinds)}")
    kind = kinds[_choice(ctx, raw["type"][1], f"{p}.type", tuple(kinds))]
    m = _mapping(ctx, node, p, kind.allowed)
    return kind.read(ctx, m, p, ctx.line_of.get(p, _line(node)), waypoints)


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
            m = _mapping(ctx, item, path, tuple(_WAYPOINT), required=("at",))
            at_node, at_path = m["at"][1], f"{path}.at"
            if (v := _value(m, "impact_angle_deg")) is not None:
                if i == 0:
                    ctx.fail(
                        f"{path}.impact_angle_deg",
                        _line(v),
                        "not allowed on the start; an impact angle belongs to the hop "
                        "that arrives at a waypoint (waypoints[1] onward)",
                    )
                angle = _WAYPOINT["impact_angle_deg"].read(ctx, v, f"{path}.impact_angle_deg")
            if (v := _value(m, "label")) is not None:
                label = _WAYPOINT["label"].read(ctx, v, f"{path}.label")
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
    kind = mission_kinds()[spec["type"]]
    if kind.extent is not None:
        return kind.extent(spec, x, y, box)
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
            variants.append(_variant(ctx, item, i, seen, base_root, base, cache, path, sha))
    base.pop("_terrain_cache")
    return Mission(
        **base,
        variants=tuple(variants),
        source=path,
        source_sha256=sha,
        line_of=MappingProxyType(dict(ctx.line_of)),
        source_name=source,
    )


def _variant(ctx: _Ctx, item: Node, i: int, seen: dict, base_root: MappingNode, base: dict,
             cache: dict, path: Path | None, sha: str) -> Variant:
    """Variant ``i`` of the list: its overrides merged into ``base_root`` (the mission's
    mapping without ``variants``; ``base``: its fields read, ``cache``: its terrain) and
    validated as a whole mission of the file ``path`` (SHA-256 ``sha``). Its lines join
    ``ctx``'s under ``variants[i].``; ``seen`` (label → index) refuses a duplicate label."""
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
    vctx = _Ctx(ctx.source, ctx.base_dir, prefix=f"{vp}.")
    fields = _mission(vctx, merged, cache)
    fields.pop("_terrain_cache")
    fields["dispersions"] = base["dispersions"]  # the mission's, for robust mode
    variant = Variant(
        label,
        Mission(
            **fields,
            variants=(),
            source=path,
            source_sha256=sha,
            line_of=MappingProxyType(dict(vctx.line_of)),
            source_name=ctx.source,
            field_prefix=f"{vp}.",
        ),
    )
    for k, line in vctx.line_of.items():
        ctx.line_of[f"{vp}.{k}"] = line
    ctx.line_of[vp] = _line(item)
    return variant


def _mission(ctx: _Ctx, root: MappingNode, terrain_cache: dict) -> dict:
    """Validate one full mission mapping; return the Mission's fields (without variants)."""
    m = _mapping(
        ctx,
        root,
        "",
        _TOP_KEYS if not ctx.prefix else _TOP_KEYS[:-1],
        required=tuple(k.key for k, _ in TOP_LEVEL if k.required),
    )
    name = _TOP["name"].read(ctx, m["name"][1], "name")
    given = {k: v for k in ("description", "seed", "hopmission") if (v := _value(m, k)) is not None}
    description, seed = (_TOP[k].read(ctx, given[k], k) if k in given else None
                         for k in ("description", "seed"))
    if "hopmission" in given:
        _TOP["hopmission"].read(ctx, given["hopmission"], "hopmission")
    gravity = _TOP["gravity"].read(ctx, m["gravity"][1], "gravity")
    terrain, spec, sub_lines, wp = _cached_terrain(ctx, m, terrain_cache)
    robot = _section(ctx, m, "robot", RobotConfig())
    guidance = _section(ctx, m, "guidance", GuidanceConfig())
    bounce = _section(ctx, m, "bounce", BounceConfig())
    if bounce.model == "mujoco":
        from .world import mujoco_engine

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
    _check_planner(ctx, root, planner, expect)
    _check_tilt(ctx, root, dispersions, bounce, robot)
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


def _check_tilt(ctx: _Ctx, root: MappingNode, dispersions, bounce, robot) -> None:
    """A dispersed attitude at touchdown needs a body that has one: MuJoCo's box (a point
    chain has no attitude, and a sphere's does not change its contact)."""
    if dispersions is None or dispersions.touchdown_tilt == 0.0:
        return
    if bounce.model != "mujoco" or robot.shape != "box":
        key = "dispersions.touchdown_tilt_deg"
        ctx.fail(key, ctx.line_of.get(key, _line(root)),
                 f"turns the robot's attitude at touchdown, which only the mujoco bounce "
                 f"model's box has (here bounce.model: {bounce.model}, robot.shape: "
                 f"{robot.shape}): set both, or remove it")


def _cached_terrain(ctx: _Ctx, m: dict, terrain_cache: dict):
    """``(terrain, spec, lines, waypoints id)`` of the mission mapping ``m``: read, or the
    one ``terrain_cache`` holds for the same terrain node (a variant that keeps the mission's
    terrain; not when its window was taken from other waypoints). ``lines`` are the terrain's
    field lines, noted in ``ctx`` either way; the id is of the waypoints node a window was
    taken around (None without one)."""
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
    return terrain, spec, sub_lines, wp


def _check_planner(ctx: _Ctx, root: MappingNode, planner, expect) -> None:
    """The checks of ``planner:`` across its keys (and ``expect:``), each naming its key."""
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
