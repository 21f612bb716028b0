"""The scene-file format as data: every table, every key, its type, unit, range and doc.

The validator (:mod:`breakdem.scene.validation`) walks a parsed TOML file
against these definitions, and ``scenes/README.md`` is generated from them
(:func:`breakdem.scene.reference.format_reference`; a test checks the README
is up to date).  Adding a key means adding one :class:`Key` here; nothing
else in the validator changes.

Conventions:

- Key names carry the unit a person reads (``radius_m``, ``sieve_upper_mm``,
  ``young_modulus_Pa``); :attr:`Key.to_si` converts the value to SI for the
  :class:`~breakdem.scene.model.Scene` tree, whose attributes drop the unit
  suffix (``radius``) and are always SI (m, kg, s, Pa, J/kg).
- Arrays of tables with several forms (``[[particles]]``, ``[[geometry]]``)
  choose the form with ``kind``; each kind has its own keys.
- Cross-key rules are data too: :attr:`TableSpec.exactly_one_of` (one of the
  alternatives must be given), :attr:`TableSpec.at_least_one_of`,
  :attr:`TableSpec.less_than` (pairs of keys that must be ordered).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

# Value types understood by the validator (see validation._check_type).
FLOAT = "float"            # a number (TOML int or float; inf allowed only where maximum is inf)
INT = "int"                # an integer
BOOL = "bool"
STR = "str"
VEC3 = "vec3"              # three numbers
DIRECTION = "direction"    # three numbers, not all zero (normalised on load)
FLOAT_LIST = "float_list"  # one or more numbers
STR_LIST = "str_list"      # a list of strings
MATERIAL = "material"      # the name of a material defined in [[materials]]
MATERIAL_PAIR = "material_pair"  # two material names
PATH = "path"              # a file path, relative to the scene file's folder
MESH_FILE = "mesh_file"    # a path to a surface mesh meshio can read (STL, OBJ, VTU, ...)
NUMBER_TABLE = "number_table"  # an inline table of name = number
SIZE_CLASSES = "size_classes"  # a list of [upper, lower] sieve pairs, upper > lower

INF = float("inf")


@dataclass(frozen=True)
class Key:
    """One key of a scene table.

    ``minimum``/``maximum`` bound the value in the file's unit (before
    ``to_si``); ``exclusive_minimum`` makes the lower bound strict (for
    quantities that must be positive).  ``choices`` lists the allowed
    strings.  ``default`` is in the file's unit; ``None`` with
    ``required=False`` means "not set" (the builder decides, as documented).
    """

    name: str
    type: str
    doc: str
    unit: str = ""
    to_si: float = 1.0
    required: bool = False
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] = ()

    @property
    def attr(self) -> str:
        """The attribute name in the Scene tree: the key without its unit suffix."""
        for suffix in ("_J_kg", "_kg_m3", "_rad_s", "_m_s2", "_m_s", "_Pa", "_mm", "_kg", "_m", "_s"):
            if self.name.endswith(suffix) and self.name != suffix:
                return self.name[: -len(suffix)]
        return self.name

    def expected(self) -> str:
        """What the key expects, in words (used in error messages and the reference)."""
        words = {
            FLOAT: "a number", INT: "an integer", BOOL: "true or false", STR: "a string",
            VEC3: "a list of 3 numbers", DIRECTION: "a list of 3 numbers, not all zero",
            FLOAT_LIST: "a list of numbers", STR_LIST: "a list of strings", MATERIAL: "the name of a material in [[materials]]",
            MATERIAL_PAIR: "a list of 2 material names", PATH: "a file path",
            MESH_FILE: "a mesh file path", NUMBER_TABLE: "a table of name = number",
            SIZE_CLASSES: "a list of [upper, lower] sieve pairs",
        }[self.type]
        if self.choices:
            words = "one of " + ", ".join(repr(c) for c in self.choices)
        bounds = []
        if self.minimum is not None:
            bounds.append(f"{'>' if self.exclusive_minimum else '>='} {self.minimum:g}")
        if self.maximum is not None and self.maximum != INF:
            bounds.append(f"<= {self.maximum:g}")
        if bounds:
            words += " " + " and ".join(bounds)
        if self.unit:
            words += f" [{self.unit}]"
        return words


@dataclass(frozen=True)
class TableSpec:
    """A table (``[name]``) or an array of tables (``[[name]]``) of a scene file."""

    name: str
    doc: str
    keys: tuple[Key, ...] = ()
    array: bool = False
    required: bool = False
    # kind -> (doc, keys); only for arrays whose entries have several forms
    kinds: dict[str, tuple[str, tuple[Key, ...]]] = field(default_factory=dict)
    exactly_one_of: tuple[tuple[str, ...], ...] = ()
    at_least_one_of: tuple[tuple[str, ...], ...] = ()
    at_most_one_of: tuple[tuple[str, ...], ...] = ()
    less_than: tuple[tuple[str, str], ...] = ()        # (a, b): value a < value b (componentwise for vec3)
    checks: tuple[str, ...] = ()                       # named cross-key checks, see validation.CHECKS
    kind_rules: dict[str, dict[str, tuple]] = field(default_factory=dict)

    def keys_for(self, kind: str | None) -> tuple[Key, ...]:
        if not self.kinds:
            return self.keys
        return self.keys + self.kinds[kind][1]

    def rules_for(self, kind: str | None, rule: str) -> tuple:
        own = getattr(self, rule)
        if kind is None:
            return own
        return own + self.kind_rules.get(kind, {}).get(rule, ())


def _material(doc="material of the particles or surface (a name from [[materials]])", required=True):
    return Key("material", MATERIAL, doc, required=required)


_VELOCITY = Key("velocity_m_s", VEC3, "initial velocity", unit="m/s", default=[0.0, 0.0, 0.0])
_ANGULAR = Key("angular_velocity_rad_s", VEC3, "initial angular velocity", unit="rad/s",
               default=[0.0, 0.0, 0.0])
_REGION_LOWER = Key("region_lower_m", VEC3, "lower corner of the box the particles are placed in",
                    unit="m", required=True)
_REGION_UPPER = Key("region_upper_m", VEC3, "upper corner of the box the particles are placed in",
                    unit="m", required=True)


SCENE = TableSpec(
    "scene", "What the scene is.",
    (
        Key("name", STR, "short name of the scene (used in output file names and logs)", required=True),
        Key("description", STR, "free text: what the scene tests", default=""),
    ),
    required=True,
)

SIMULATION = TableSpec(
    "simulation", "How the simulation runs: backend, precision, seed, gravity, time step.",
    (
        Key("backend", STR, "where the kernels run: 'auto' picks a GPU when Taichi finds one",
            default="cpu", choices=("cpu", "gpu", "auto")),
        Key("precision", STR, "floating-point precision of the kernels", default="f64",
            choices=("f64", "f32")),
        Key("seed", INT, "the one seed of all randomness (placement, sizes, fracture energies)",
            default=0, minimum=0),
        Key("gravity_m_s2", VEC3, "acceleration of gravity", unit="m/s²", default=[0.0, 0.0, -9.81]),
        Key("dt_s", FLOAT, "time step; when not set, dt_safety × the Rayleigh time of the stiffest, "
            "smallest particle (a dt above the stability limit is refused)", unit="s",
            minimum=0.0, exclusive_minimum=True),
        Key("dt_safety", FLOAT, "fraction of the Rayleigh time used as time step when dt_s is not set "
            "(the engine refuses more than 0.3)", default=0.2, minimum=0.0, maximum=0.3,
            exclusive_minimum=True),
        Key("capacity", INT, "particle slots to allocate; when not set, the initial count "
            "(or breakage.max_particles when breakage is on)", minimum=1),
    ),
)

DOMAIN = TableSpec(
    "domain", "The box that bounds the scene: infinite planes are drawn clipped to it in the "
    "VTK output. When not given, the bounding box of particles and geometry, enlarged by 10 %.",
    (
        Key("lower_m", VEC3, "lower corner", unit="m", required=True),
        Key("upper_m", VEC3, "upper corner", unit="m", required=True),
    ),
    less_than=(("lower_m", "upper_m"),),
)

MATERIALS = TableSpec(
    "materials", "Materials, each by name. A material comes from a row of the material library "
    "(`table`), from a material TOML file (`file`) or inline (no `table` nor `file`); any key "
    "given here overrides the source. Particles need density, Young's modulus and Poisson ratio "
    "(the paper's tables give none of them, so the scene must, unless the library row has them); "
    "walls may use `young_modulus_Pa = inf` (rigid).",
    (
        Key("name", STR, "the name the rest of the scene uses for this material", required=True),
        Key("table", STR, "name of a material-library row (e.g. 'Pedra Sul granulite'; "
            "`breakdem model --list-materials` shows them), case-insensitive"),
        Key("file", PATH, "a material TOML file (breakdem.materials format)"),
        Key("density_kg_m3", FLOAT, "density", unit="kg/m³", minimum=0.0, exclusive_minimum=True),
        Key("young_modulus_Pa", FLOAT, "Young's modulus (inf: rigid)", unit="Pa", minimum=0.0,
            maximum=INF, exclusive_minimum=True),
        Key("poisson_ratio", FLOAT, "Poisson's ratio", minimum=-1.0, maximum=0.5,
            exclusive_minimum=True),
        Key("breakage", NUMBER_TABLE, "overrides of breakage-model parameters, with the keys of "
            "material files (units in the names), e.g. `{ sigma = 0.9, E_inf_J_kg = 150.0 }`; "
            "needs `table` or `file`", default={}),
    ),
    array=True, required=True,
    at_most_one_of=(("table", "file"),),   # a row and a file at once would be ambiguous
)

CONTACT_MODEL = TableSpec(
    "contact_model", "Contact-law choices and the default contact parameters of every material "
    "pair not listed in [[contacts]].",
    (
        Key("normal", STR, "normal force law", default="hertz", choices=("hertz",)),
        Key("damping", STR, "normal damping variant: 'tsuji' = Tsuji-type viscous damping, force "
            "allowed to become attractive (LIGGGHTS default); 'tsuji_clipped' = same damping, force "
            "clipped at zero, beta corrected so the restitution is still exact",
            default="tsuji", choices=("tsuji", "tsuji_clipped")),
        Key("tangential", STR, "tangential law", default="mindlin_history", choices=("mindlin_history",)),
        Key("rolling", STR, "rolling resistance law ('constant_torque': Ai et al. 2011 type A; "
            "active where rolling_friction > 0)", default="constant_torque", choices=("constant_torque",)),
        Key("restitution", FLOAT, "default coefficient of restitution", default=0.5, minimum=0.0,
            maximum=1.0, exclusive_minimum=True),
        Key("friction", FLOAT, "default sliding friction coefficient", default=0.5, minimum=0.0),
        Key("rolling_friction", FLOAT, "default rolling friction coefficient (0: off)", default=0.0,
            minimum=0.0),
    ),
)

CONTACTS = TableSpec(
    "contacts", "Contact parameters of one material pair (symmetric; a material with itself is "
    "a pair too). Particle–particle and particle–wall contacts use the same law.",
    (
        Key("materials", MATERIAL_PAIR, "the two materials, e.g. ['ore', 'steel']", required=True),
        Key("restitution", FLOAT, "coefficient of restitution", minimum=0.0, maximum=1.0,
            exclusive_minimum=True),
        Key("friction", FLOAT, "sliding friction coefficient", minimum=0.0),
        Key("rolling_friction", FLOAT, "rolling friction coefficient (0: off)", minimum=0.0),
    ),
    array=True,
)

PARTICLES = TableSpec(
    "particles", "Particle populations. `kind` chooses the form.",
    (
        Key("kind", STR, "the form of the population", required=True,
            choices=("single", "size_class", "bed")),
        _material(),
    ),
    array=True, required=True,
    kinds={
        "single": ("One sphere at a given position.", (
            Key("position_m", VEC3, "centre", unit="m", required=True),
            Key("radius_m", FLOAT, "radius", unit="m", required=True, minimum=0.0,
                exclusive_minimum=True),
            _VELOCITY, _ANGULAR,
        )),
        "size_class": ("`count` spheres of one size class (between two sieves), placed at random "
                       "without overlap in a region (e.g. the particles of a drop-weight or "
                       "projection test, far apart).", (
            Key("count", INT, "number of particles", required=True, minimum=1),
            Key("sieve_upper_mm", FLOAT, "upper sieve of the size class", unit="mm", to_si=1e-3,
                required=True, minimum=0.0, exclusive_minimum=True),
            Key("sieve_lower_mm", FLOAT, "lower sieve of the size class", unit="mm", to_si=1e-3,
                required=True, minimum=0.0, exclusive_minimum=True),
            Key("sizing", STR, "how diameters are drawn within the class: 'geometric_mean' gives "
                "every particle the representative size sqrt(upper·lower) (Tavares 2022, Eq. 10's d); "
                "'uniform' draws the diameter uniformly between the sieves", default="geometric_mean",
                choices=("geometric_mean", "uniform")),
            _REGION_LOWER, _REGION_UPPER, _VELOCITY,
        )),
        "bed": ("A bed of particles with a size distribution (mass fractions between consecutive "
                "sieves), packed (random loose placement, at rest) or poured (placed on a lattice "
                "and let fall under gravity for `settle_time_s` before anything else happens).", (
            Key("sieves_mm", FLOAT_LIST, "sieve series, coarsest first (n+1 sieves bound n classes)",
                unit="mm", to_si=1e-3, required=True, minimum=0.0, exclusive_minimum=True),
            Key("mass_fractions", FLOAT_LIST, "mass fraction of each class, same order, summing to 1",
                required=True, minimum=0.0, maximum=1.0),
            Key("count", INT, "number of particles", minimum=1),
            Key("mass_kg", FLOAT, "total mass of the bed", unit="kg", minimum=0.0,
                exclusive_minimum=True),
            Key("placement", STR, "'packed' or 'poured'", default="packed", choices=("packed", "poured")),
            Key("settle_time_s", FLOAT, "time the bed settles under gravity before the striker or "
                "target phase starts (poured beds)", unit="s", default=0.0, minimum=0.0),
            _REGION_LOWER, _REGION_UPPER,
        )),
    },
    less_than=(),
    kind_rules={
        "size_class": {"less_than": (("sieve_lower_mm", "sieve_upper_mm"),
                                     ("region_lower_m", "region_upper_m"))},
        "bed": {"less_than": (("region_lower_m", "region_upper_m"),),
                "exactly_one_of": (("count", "mass_kg"),),
                "checks": ("descending:sieves_mm", "fractions_of:mass_fractions:sieves_mm")},
    },
)

GEOMETRY = TableSpec(
    "geometry", "Walls, meshes and the test devices. `kind` chooses the form.",
    (
        Key("kind", STR, "the form of the body", required=True,
            choices=("plane", "box", "mesh", "anvil", "striker", "target")),
        _material("material of the surface"),
    ),
    array=True,
    kinds={
        "plane": ("An infinite plane (drawn clipped to the domain box).", (
            Key("point_m", VEC3, "a point of the plane", unit="m", required=True),
            Key("normal", DIRECTION, "normal, pointing into the domain (towards the particles)",
                required=True),
            Key("velocity_m_s", VEC3, "constant prescribed velocity", unit="m/s",
                default=[0.0, 0.0, 0.0]),
        )),
        "box": ("Six inward-facing planes bounding a box.", (
            Key("lower_m", VEC3, "lower corner", unit="m", required=True),
            Key("upper_m", VEC3, "upper corner", unit="m", required=True),
        )),
        "mesh": ("A triangle surface from a file (any format meshio reads).", (
            Key("file", MESH_FILE, "mesh file, relative to the scene file", required=True),
            Key("scale", FLOAT, "factor applied to the file's coordinates to get metres",
                default=1.0, minimum=0.0, exclusive_minimum=True),
            Key("translate_m", VEC3, "offset added after scaling", unit="m", default=[0.0, 0.0, 0.0]),
            Key("velocity_m_s", VEC3, "constant prescribed velocity", unit="m/s",
                default=[0.0, 0.0, 0.0]),
        )),
        "anvil": ("The fixed horizontal anvil of a drop-weight tester: a plane facing +z.", (
            Key("height_m", FLOAT, "z of the anvil face", unit="m", default=0.0),
            Key("size_m", FLOAT, "side of the square drawn in the output", unit="m", default=0.1,
                minimum=0.0, exclusive_minimum=True),
        )),
        "striker": ("The flat-faced drop weight: a rigid body of given mass, face down, that moves "
                    "along z under gravity and contact forces. It starts `gap_m` above the "
                    "highest particle with the speed it would have after falling the drop height "
                    "(v = sqrt(2 g h)), so no steps are spent in free fall. The drop height is "
                    "given or follows from the specific impact energy by Tavares 2022, Eq. 2: "
                    "Ek = m g h / m̄p.", (
            Key("mass_kg", FLOAT, "striker mass m", unit="kg", required=True, minimum=0.0,
                exclusive_minimum=True),
            Key("drop_height_m", FLOAT, "net drop height h (striker face to particle top)", unit="m",
                minimum=0.0, exclusive_minimum=True),
            Key("impact_energy_J_kg", FLOAT, "specific impact energy Ek (Eq. 2)", unit="J/kg",
                minimum=0.0, exclusive_minimum=True),
            Key("energy_basis", STR, "mass m̄p in Eq. 2: 'mean_particle' (the paper's: mean particle "
                "mass) or 'total' (energy per unit mass of all particles, for beds)",
                default="mean_particle", choices=("mean_particle", "total")),
            Key("gap_m", FLOAT, "start gap between striker face and the highest particle top; "
                "when not set, 1 % of the smallest particle radius", unit="m", minimum=0.0),
            Key("impacts", INT, "number of impacts: after each rebound, once everything is at rest, "
                "the striker is started again from just above (repeated impacts)", default=1,
                minimum=1),
            Key("size_m", FLOAT, "side of the square face drawn in the output", unit="m", default=0.05,
                minimum=0.0, exclusive_minimum=True),
        )),
        "target": ("A fixed target plate for projected particles: every particle starts with "
                   "velocity −v·normal, v given or from the specific impact energy by "
                   "Tavares 2022, Eq. 1: Ek = v²/2.", (
            Key("point_m", VEC3, "a point of the target face", unit="m", required=True),
            Key("normal", DIRECTION, "normal of the face, pointing towards the particles",
                required=True),
            Key("impact_velocity_m_s", FLOAT, "impact speed v", unit="m/s", minimum=0.0,
                exclusive_minimum=True),
            Key("impact_energy_J_kg", FLOAT, "specific impact energy Ek (Eq. 1)", unit="J/kg",
                minimum=0.0, exclusive_minimum=True),
            Key("size_m", FLOAT, "side of the square drawn in the output", unit="m", default=0.1,
                minimum=0.0, exclusive_minimum=True),
        )),
    },
    kind_rules={
        "box": {"less_than": (("lower_m", "upper_m"),)},
        "mesh": {},
        "striker": {"exactly_one_of": (("drop_height_m", "impact_energy_J_kg"),)},
        "target": {"exactly_one_of": (("impact_velocity_m_s", "impact_energy_J_kg"),)},
    },
)

CAMPAIGN = TableSpec(
    "campaign", "A campaign of single-particle tests side by side in one run: one test per cell of "
    "a grid of size classes × specific energies × replicates, each cell its own device (a "
    "drop weight: anvil and striker; an impact: the particle projected onto a target), so no test "
    "touches another (particles of different cells never meet; each striker acts on its own "
    "cell). The campaign places the particles and the devices: a campaign scene has no "
    "[[particles]] nor [[geometry]]. Each test's row is in `tests.csv`, the product of each "
    "(size class, energy) in `campaign_products.csv`; `breakdem report` holds them to the model.",
    (
        Key("test", STR, "the test of every cell: 'drop_weight' (the particle rests on the anvil, "
            "the striker starts just above it with the speed of the drop height of Tavares 2022, "
            "Eq. 2, for the cell's specific energy and its particle's mass) or 'impact' (the "
            "particle starts just above a target plate moving at v = sqrt(2 Ek), Eq. 1)",
            required=True, choices=("drop_weight", "impact")),
        _material("material of the tested particles"),
        Key("device_material", MATERIAL, "material of the anvil, striker and target", required=True),
        Key("size_classes_mm", SIZE_CLASSES, "the size classes, each as its [upper, lower] sieves, "
            "e.g. [[31.5, 26.5], [22.4, 19.0]]", unit="mm", to_si=1e-3, required=True, minimum=0.0,
            exclusive_minimum=True),
        Key("sizing", STR, "diameters within a class: 'geometric_mean' (every particle the "
            "representative size sqrt(upper·lower), Eq. 10's d) or 'uniform' (drawn uniformly "
            "between the sieves)", default="geometric_mean", choices=("geometric_mean", "uniform")),
        Key("specific_energies_J_kg", FLOAT_LIST, "the nominal specific impact energies Ek of the "
            "series (each size class is tested at each)", unit="J/kg", required=True, minimum=0.0,
            exclusive_minimum=True),
        Key("replicates", INT, "tests per (size class, energy)", required=True, minimum=1),
        Key("impacts", INT, "impacts per test (drop weight): once every striker has rebounded, the tests "
            "whose particle broke are done and each survivor is put back where it started, at rest, and "
            "struck again from the same height (repeated impacts on the survivors)", default=1, minimum=1),
        Key("striker_mass_kg", FLOAT, "mass of each drop weight (test = 'drop_weight')", unit="kg",
            minimum=0.0, exclusive_minimum=True),
        Key("gap_m", FLOAT, "start gap between the particle and the striker face or target; when "
            "not set, 1 % of the particle radius", unit="m", minimum=0.0),
        Key("cell_pitch", FLOAT, "distance between neighbouring cells, in diameters of the largest "
            "class (cells are isolated whatever the pitch; it sets how the run looks in ParaView)",
            default=2.5, minimum=1.0),
    ),
)

BREAKAGE = TableSpec(
    "breakage", "Particle breakage (Tavares UFRJ model) inside the DEM: stressing events, damage "
    "(Eqs. 11-12), surface breakage (Eq. 15) and replacement of broken particles by progeny "
    "(Eqs. 16-21), see breakdem.breakage.coupling. Every breakable material needs the model's "
    "parameters, gamma (Eq. 12) included; a run with breakage resumes from its checkpoints.",
    (
        Key("enabled", BOOL, "break particles", default=False),
        Key("model", STR, "breakage model", default="tavares_ufrj", choices=("tavares_ufrj",)),
        Key("min_resolved_size_mm", FLOAT, "smallest progeny diameter simulated as a particle; "
            "finer fragments are kept as unresolved fines (mass and size distribution)", unit="mm",
            to_si=1e-3, default=1.0, minimum=0.0, exclusive_minimum=True),
        Key("max_progeny_per_parent", INT, "cap on resolved progeny spheres per broken particle",
            default=20, minimum=1),
        Key("max_particles", INT, "cap on the total number of particles (sets the capacity)",
            minimum=1),
        Key("min_event_energy_J_kg", FLOAT, "stressing events below this specific energy are "
            "ignored (the model has no threshold; this is for speed)", unit="J/kg", default=0.0,
            minimum=0.0),
        Key("replace_at", STR, "when a particle whose absorbed energy reached its fracture energy "
            "is replaced by its progeny: 'fracture' (at once; its t10 from Eq. 21 at eEk = E, Eq. 22, "
            "and the progeny take the rest of the load and may break again in the same impact) or "
            "'end_of_loading' (when its loading work stops growing, t10 from Eq. 21 at the whole "
            "loading work: one stressing event per particle, the reading of Eqs. 20 and 23)",
            default="fracture", choices=("fracture", "end_of_loading")),
    ),
)

STOP = TableSpec(
    "stop", "When the run ends: after `duration_s`, or when a condition holds (whichever first; "
    "`max_duration_s` bounds condition-driven runs).",
    (
        Key("duration_s", FLOAT, "simulated time to run", unit="s", minimum=0.0, exclusive_minimum=True),
        Key("until_rest", BOOL, "stop when every particle has stayed slower than rest_speed_m_s for "
            "the rest window (the longer of 8 rest_speed/g, which tells a bounce from rest, and 5 table "
            "intervals); with a striker, after its last impact (the parked striker does not count)",
            default=False),
        Key("until_striker_rebound", BOOL, "stop when the striker has rebounded (moves up after its "
            "last impact)", default=False),
        Key("rest_speed_m_s", FLOAT, "speed below which a body counts as at rest", unit="m/s",
            default=1e-3, minimum=0.0, exclusive_minimum=True),
        Key("max_duration_s", FLOAT, "upper bound on simulated time for condition-driven runs",
            unit="s", default=10.0, minimum=0.0, exclusive_minimum=True),
        Key("max_steps", INT, "upper bound on the number of time steps", minimum=1),
    ),
    required=True,
    at_least_one_of=(("duration_s", "until_rest", "until_striker_rebound"),),
)
# (until_rest and until_striker_rebound count as given only when true: see validation.)

OUTPUT = TableSpec(
    "output", "What is written, and how often (times in simulated seconds).",
    (
        Key("directory", PATH, "output folder, relative to where `breakdem run` is called; "
            "`--out` overrides it; when not set, runs/<scene name>", default=None),
        Key("snapshot_interval_s", FLOAT, "time between VTK snapshots (0: first and last only)",
            unit="s", default=0.0, minimum=0.0),
        Key("table_interval_s", FLOAT, "time between rows of the striker table and checks of the "
            "stop conditions (0: every snapshot); energies and the size distribution are written "
            "with every snapshot", unit="s", default=0.0, minimum=0.0),
        Key("checkpoint_interval_s", FLOAT, "simulated time between checkpoints for --resume (0: none; "
            "checkpoint_wall_interval_s applies either way)", unit="s", default=0.0, minimum=0.0),
        Key("checkpoint_wall_interval_s", FLOAT, "wall-clock time between checkpoints for --resume, "
            "checked after every chunk of steps (0: none); a checkpoint is also written at the start "
            "and at an interruption", unit="s", default=60.0, minimum=0.0),
        Key("sieves_mm", FLOAT_LIST, "sieve series of the product size distribution table, coarsest "
            "first; when not set, a root-2 series from the largest particle down", unit="mm",
            to_si=1e-3, minimum=0.0, exclusive_minimum=True),
        Key("vtk", BOOL, "write VTK snapshots", default=True),
    ),
    checks=("descending:sieves_mm",),
)

SMALL = TableSpec(
    "small", "The scene's small form, for CI and quick checks: `breakdem run SCENE --small` "
    "applies these overrides before any `--set`. Each scene has a realistic form (the file) "
    "and a small one (the file with these overrides); `breakdem validate` checks both.",
    (
        Key("set", STR_LIST, "overrides in --set syntax, e.g. [\"stop.duration_s = 1e-4\", "
            "\"particles[0].count = 5\"]", default=[]),
    ),
)

TABLES: tuple[TableSpec, ...] = (SCENE, SIMULATION, DOMAIN, MATERIALS, CONTACT_MODEL, CONTACTS,
                                 PARTICLES, GEOMETRY, CAMPAIGN, BREAKAGE, STOP, OUTPUT, SMALL)
TABLES_BY_NAME = {t.name: t for t in TABLES}
