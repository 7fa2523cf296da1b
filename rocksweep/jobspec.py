"""Job files: TOML in, one validated, frozen ``JobSpec`` out.

A job names a block, the simulate parameters it holds fixed, the grid axes it sweeps, the run
settings of every cell, what to keep, and where the atlas goes::

    schema_version = 1
    name = "small"
    [block]                      # psi (rad), or B and H (m); absent: psi = atan(1/4)
    B = 1.0
    H = 4.0
    [parameters]                 # fixed simulate parameters; A_h (here or on the grid) is
                                 # required, the others have the defaults of rocksweep.vocabulary
                                 # (A_v, phases, theta0, dtheta0: 0; e: Housner's value for psi;
                                 # Omega: 15.708; Omega_v: = Omega), the same as simulate's
    e = 0.912
    Omega = 15.708
    [grid]                       # axes in this order are the atlas dimensions
    A_h = { start = 1.0, stop = 5.0, step = 0.5 }
    A_v = { start = 0.0, stop = 2.0, num = 5 }
    [settings]                   # the classifier's settings and the kernel's run settings
    transient = 100.0
    window = 50.0
    rtol = 1e-9
    [output]
    path = "out/small.nc"
    lyapunov = true
    strobe_points = 0
    [sweep]                      # how the work is cut; never changes a result
    chunk_size = 8
    max_cells = 2_000_000        # a new atlas above 10^6 cells must say so (or run with --yes)
    [robustness]                 # optional: extra starts per cell, for multistability
    starts = 3                   # each cell also runs from these 3 starts (the same in every cell)
    theta0 = [-0.1, 0.1]         # drawn uniformly in this box (rocksweep.starts.DEFAULT_BOX)
    dtheta0 = [-0.5, 0.5]
    seed = 0                     # numpy's default_rng(seed)

With ``[robustness]`` every cell records ``n_attractors`` (distinct attractors reached from its
start and the extra ones, by ``rocksweep.analysis.attractors``' rules) and ``label_agreement`` (the fraction
of the extra starts whose label, regime and period, is the cell's).

An axis is ``{start, stop, step}`` (``stop`` included when it falls on the grid),
``{start, stop, num}`` (evenly spaced, both ends included), ``{values = [...]}`` or a bare list;
its values must be finite and strictly increasing. All quantities are normalised as in
docs/model.md §1. Every error names the key, the value and what was expected, and is raised
before any cell is computed.
"""
from __future__ import annotations

import array
import dataclasses
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterator

import numpy as np

from rocksweep.model import HOUSNER_PSI_LIMIT, Block, housner_restitution
from rocksweep.validation import RULES, RUN_RULES, classifier_run_problem, problem
from rocksweep.vocabulary import PAPER_PSI, PARAMETERS, REQUIRED, Parameter  # noqa: F401 - re-exported
from rocksweep.plain import plain
from rocksweep.settings import ClassifySettings
from rocksweep.starts import DEFAULT_BOX, initial_conditions_for

SCHEMA_VERSION = 1
TOP_LEVEL_KEYS = ("schema_version", "name", "description", "block", "parameters", "grid", "settings",
                  "output", "sweep", "robustness")
MAX_ROBUSTNESS_STARTS = 1000     # extra runs per cell: more is a typo, not a job
# An axis longer than this is a typo, not a job.
MAX_AXIS_CELLS = 10_000_000
MAX_JOB_CELLS = 1_000_000_000


class JobError(ValueError):
    """A job file that cannot run; the message names the file, the key, the value and the rule."""


def _rule(name: str) -> Callable[[Any], str | None]:
    """The check of ``name`` from the one table of rules (rocksweep.validation), which simulate
    applies too; rules that depend on psi are checked once the job's psi is known."""
    return lambda value: problem(name, value)


@dataclass(frozen=True)
class RunSetting:
    """A keyword of ``simulate`` that is the same for every cell of a job."""

    kind: type
    check: Callable[[Any], str | None]


RUN_SETTINGS: dict[str, RunSetting] = {
    name: RunSetting(RUN_RULES[name].kind, _rule(name)) for name in
    ("rtol", "atol", "method", "overturn_angle", "overturn_criterion", "strobe_on", "paper_step", "max_steps",
     "max_events")
}
# What a job gets for a parameter it neither fixes nor sweeps: the vocabulary's one set of
# defaults, the same as simulate's and rocksweep cell's (e: Housner's value, Omega_v: = Omega).
PARAMETER_DEFAULTS = {name: p.default for name, p in PARAMETERS.items()
                      if isinstance(p.default, float) and name != "psi"}
REQUIRED_PARAMETERS = tuple(name for name, p in PARAMETERS.items() if p.default == REQUIRED)
# Keywords of simulate the classifier sets for each cell: a job may not give them.
CLASSIFIER_CONTROLLED = ("t_end", "t_eval", "strobe_from", "lyapunov", "lyapunov_from", "periodic_candidates",
                         "candidate_after")   # candidate_tol is the classifier's own setting: a job may set it


@dataclass(frozen=True, eq=False)
class Axis:
    """One grid dimension: a simulate parameter and its values, strictly increasing, as a read-only
    float64 array. An axis given as ``{start, stop, num}`` or ``{start, stop, step}`` keeps that
    ``recipe`` (its keys and numbers, in the job file's order) beside the array, and ``rows`` when
    it is rows ``rows[0]:rows[1]`` of the recipe's values (the first axis of an atlas's part).

    Why an array: a 10^6-long axis held as Python floats cost every rank 76 MiB to parse
    (BENCHMARKS.md, "The master's ceiling"), against 8 MB for its values."""

    name: str
    values: np.ndarray
    recipe: tuple[tuple[str, float | int], ...] = ()
    rows: tuple[int, int] | None = None

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float64, copy=True).reshape(-1) if not (
            isinstance(self.values, np.ndarray) and self.values.dtype == np.float64 and self.values.ndim == 1
            and not self.values.flags.writeable) else self.values
        values.flags.writeable = False
        object.__setattr__(self, "values", values)

    @property
    def size(self) -> int:
        return int(self.values.size)

    @property
    def units(self) -> str:
        return PARAMETERS[self.name].units

    @property
    def long_name(self) -> str:
        return PARAMETERS[self.name].long_name

    def cut(self, start: int, stop: int) -> "Axis":
        """Rows ``start:stop`` of this axis (a view of its values), its recipe kept with the rows."""
        first = 0 if self.rows is None else self.rows[0]
        rows = (first + start, first + min(stop, self.size)) if self.recipe else None
        return Axis(self.name, self.values[start:stop], self.recipe, rows)

    def stored(self) -> Any:
        """The axis as an atlas's ``rocksweep_job_canonical`` keeps it: its recipe (with ``rows`` when
        cut), or its values (written as a JSON list)."""
        if not self.recipe:
            return self.values
        out: dict[str, Any] = dict(self.recipe)
        if self.rows is not None:
            out["rows"] = list(self.rows)
        return out

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Axis):
            return NotImplemented
        return (self.name, self.recipe, self.rows) == (other.name, other.recipe, other.rows) and np.array_equal(
            self.values, other.values)

    def __hash__(self) -> int:
        return hash((self.name, self.recipe, self.rows, self.size, self.values[:1].tobytes(), self.values[-1:].tobytes()))

    def __reduce__(self) -> tuple:
        # through __init__, so that an unpickled axis (on a worker) is read-only too
        return (Axis, (self.name, self.values, self.recipe, self.rows))


@dataclass(frozen=True)
class OutputSpec:
    """What the atlas keeps: its path, the exponent, and the last ``strobe_points`` strobes per cell."""

    path: str
    lyapunov: bool = True
    strobe_points: int = 0


@dataclass(frozen=True)
class SweepSpec:
    """How the work is cut: cells per chunk (None: chosen from the job and the ranks), seconds between
    flushes of the atlas, the size this job is allowed to be. None changes a result."""

    chunk_size: int | None = None
    flush_seconds: float = 5.0
    max_cells: int | None = None     # a new atlas above rocksweep.sweep.sizing.DEFAULT_MAX_CELLS needs it (or --yes)


@dataclass(frozen=True)
class RobustnessSpec:
    """``[robustness]``: ``starts`` extra initial conditions per cell, uniform in the box
    (``theta0`` and ``dtheta0`` ranges, in Theta and dTheta/dtau) with numpy's default_rng(seed);
    the same starts in every cell, so that the atlas does not depend on how the grid is cut."""

    starts: int
    theta0: tuple[float, float]
    dtheta0: tuple[float, float]
    seed: int

    def initial_conditions(self) -> np.ndarray:
        """The (starts, 2) extra starts (Theta0, Theta0'), as ``rocksweep.analysis.attractors`` draws them."""
        return initial_conditions_for(n=self.starts, box=(self.theta0, self.dtheta0), seed=self.seed)[0]

    def canonical(self) -> dict[str, Any]:
        return {"starts": self.starts, "theta0": list(self.theta0), "dtheta0": list(self.dtheta0), "seed": self.seed}


@dataclass(frozen=True)
class JobSpec:
    """A validated job. ``fixed`` holds every simulate parameter not on the grid (``e`` may be None:
    Housner's value per cell); ``run`` the run settings; ``settings`` the classifier settings given."""

    schema_version: int
    name: str
    description: str
    block: tuple[tuple[str, float], ...]
    fixed: tuple[tuple[str, float | None], ...]
    axes: tuple[Axis, ...]
    run: tuple[tuple[str, Any], ...]
    settings: tuple[tuple[str, Any], ...]
    output: OutputSpec
    sweep: SweepSpec
    text: str
    source: str
    robustness: RobustnessSpec | None = None

    @property
    def shape(self) -> tuple[int, ...]:
        return tuple(axis.size for axis in self.axes)

    @property
    def n_cells(self) -> int:
        return math.prod(self.shape)

    @property
    def axis_names(self) -> tuple[str, ...]:
        return tuple(axis.name for axis in self.axes)

    def axis(self, name: str) -> Axis:
        for axis in self.axes:
            if axis.name == name:
                return axis
        raise KeyError(f"job {self.name!r} has no axis {name!r}; its axes: {', '.join(self.axis_names)}")

    def classify_settings(self) -> ClassifySettings:
        """The ``rocksweep.settings.ClassifySettings`` of every cell (``lyapunov`` from ``output``)."""
        return ClassifySettings(**dict(self.settings), lyapunov=self.output.lyapunov)

    def cell_kwargs(self, index: tuple[int, ...]) -> dict[str, Any]:
        """The simulate keywords of the cell at grid ``index`` (one integer per axis)."""
        kwargs: dict[str, Any] = dict(self.fixed)
        for axis, i in zip(self.axes, index):
            kwargs[axis.name] = float(axis.values[i])
        kwargs.update(self.run)
        return kwargs

    def canonical(self) -> dict[str, Any]:
        """Everything that decides the atlas's numbers, as plain JSON types but for each axis's
        values, its read-only float64 array: two jobs with equal canonical forms compute the same
        atlas (name, description, path and sweep do not count)."""
        settings = dataclasses.asdict(self.classify_settings())
        out = {
            "schema_version": self.schema_version,
            "fixed": {k: v for k, v in self.fixed},
            "axes": {axis.name: axis.values for axis in self.axes},
            "run": {k: v for k, v in self.run},
            "settings": {k: plain(v) for k, v in settings.items()},
            "strobe_points": self.output.strobe_points,
        }
        if self.robustness is not None:  # absent otherwise: the atlases of earlier jobs keep their fingerprints
            out["robustness"] = self.robustness.canonical()
        return out

    def canonical_pieces(self) -> Iterator[str]:
        """The text ``json.dumps(canonical, sort_keys=True, allow_nan=True)`` gives the canonical form
        with each axis as a list, in pieces (an axis's values a block at a time), so that the whole
        text, 16 MB for a 10^6-long axis, never exists."""
        return json_pieces(self.canonical())

    def fingerprint(self) -> str:
        """sha256 of the canonical form's JSON text (``canonical_pieces``): the same, bit for bit, as
        when the axes were lists, so that every atlas made before resumes."""
        cached = self.__dict__.get("_fingerprint")
        if cached is None:
            digest = hashlib.sha256()
            for piece in self.canonical_pieces():
                digest.update(piece.encode())
            cached = digest.hexdigest()
            self.__dict__["_fingerprint"] = cached   # frozen: the fields cannot change, nor can it
        return cached

    def stored_canonical(self) -> dict[str, Any]:
        """The canonical form as an atlas keeps it (``rocksweep_job_canonical``): an axis given by a
        recipe as that recipe (``Axis.stored``: a few numbers, not its every value), an axis given by
        its values as the array (written as a list). ``stored_axis_values`` gives the values back."""
        out = self.canonical()
        out["axes"] = {axis.name: axis.stored() for axis in self.axes}
        return out

    def stored_canonical_text(self) -> str:
        """``stored_canonical`` as JSON, keys sorted."""
        return "".join(json_pieces(self.stored_canonical()))


# --- the canonical form as JSON, in pieces ------------------------------------------------------

JSON_BLOCK = 4096   # axis values encoded at a time


def _json_float(value: float) -> str:
    """A float as ``json.dumps(..., allow_nan=True)`` writes it."""
    if value != value:
        return "NaN"
    if value == math.inf:
        return "Infinity"
    if value == -math.inf:
        return "-Infinity"
    return float.__repr__(value)


def _array_pieces(values: np.ndarray) -> Iterator[str]:
    """A float64 array as the JSON list ``json.dumps(values.tolist())`` would be, a block at a time:
    no list of Python floats, no text of the whole array."""
    yield "["
    for start in range(0, values.size, JSON_BLOCK):
        block = np.ascontiguousarray(values[start:start + JSON_BLOCK], dtype=np.float64)
        # a finite float as json writes it is its repr; the others by _json_float
        text = ", ".join(map(float.__repr__ if np.isfinite(block).all() else _json_float, array.array("d", block.tobytes())))
        yield text if start == 0 else ", " + text
    yield "]"


def json_pieces(value: Any) -> Iterator[str]:
    """``json.dumps(value, sort_keys=True, allow_nan=True)`` in pieces, for a tree of dicts whose
    leaves are JSON values or float64 arrays (written as lists)."""
    if isinstance(value, np.ndarray):
        yield from _array_pieces(value)
    elif isinstance(value, dict):
        yield "{"
        for i, key in enumerate(sorted(value)):
            yield (", " if i else "") + json.dumps(key) + ": "
            yield from json_pieces(value[key])
        yield "}"
    else:
        yield json.dumps(value, sort_keys=True, allow_nan=True)


# --- parsing -----------------------------------------------------------------------------------

class _Reader:
    """Reads one job document, turning every rule it breaks into a JobError that names the key."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, key: str, value: Any, expected: str) -> JobError:
        return JobError(f"{self.source}: `{key}` must be {expected} (got {value!r})")

    def table(self, doc: dict[str, Any], key: str, required: bool = False) -> dict[str, Any]:
        value = doc.get(key.rsplit(".", 1)[-1])
        if value is None:
            if required:
                raise JobError(f"{self.source}: missing table `[{key}]`")
            return {}
        if not isinstance(value, dict):
            raise self.fail(key, value, "a table")
        return value

    def known(self, table: dict[str, Any], prefix: str, allowed: tuple[str, ...] | list[str]) -> None:
        for key in table:
            if key not in allowed:
                raise JobError(f"{self.source}: unknown key `{prefix}{key}`; expected one of: "
                               f"{', '.join(allowed)}")

    def number(self, key: str, value: Any) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.fail(key, value, "a number")
        number = float(value)
        if not math.isfinite(number):
            raise self.fail(key, value, "a finite number")
        return number

    def integer(self, key: str, value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(key, value, "an integer")
        return int(value)

    def parameter(self, key: str, name: str, value: Any) -> float:
        number = self.number(key, value)
        expected = problem(name, number)
        if expected is not None:
            raise self.fail(key, value, expected)
        return number


def _grid_axis(reader: _Reader, name: str, spec: Any) -> Axis:
    """The axis ``grid.name`` of the job: its values as a float64 array, and its recipe if it has one."""
    key = f"grid.{name}"
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict):
        raise reader.fail(key, spec, "a table {start, stop, step}, {start, stop, num}, {values} or a list")
    given = set(spec)
    forms = ({"values"}, {"start", "stop", "step"}, {"start", "stop", "num"})
    if given not in forms:
        raise reader.fail(key, spec, "exactly one of {start, stop, step}, {start, stop, num}, {values}")
    recipe: tuple[tuple[str, float | int], ...] = ()
    if "values" in spec:
        raw = spec["values"]
        if not isinstance(raw, list) or not raw:
            raise reader.fail(f"{key}.values", raw, "a non-empty list of numbers")
        if not all(type(v) is float or type(v) is int for v in raw):   # bools and strings are refused by name
            for i, v in enumerate(raw):
                reader.number(f"{key}.values[{i}]", v)
        values = np.fromiter(map(float, raw), dtype=np.float64, count=len(raw))
        finite = np.isfinite(values)
        if not finite.all():
            i = int(np.argmin(finite))
            reader.number(f"{key}.values[{i}]", raw[i])
        rising = values[1:] > values[:-1]
        if not rising.all():
            i = int(np.argmin(rising)) + 1
            raise JobError(f"{reader.source}: `{key}.values` must be strictly increasing "
                           f"(got {float(values[i - 1])!r} then {float(values[i])!r} at [{i - 1}], [{i}])")
    else:
        start = reader.number(f"{key}.start", spec["start"])
        stop = reader.number(f"{key}.stop", spec["stop"])
        if stop < start:
            raise JobError(f"{reader.source}: `{key}.stop` must be >= `{key}.start` (got {stop!r} < {start!r})")
        if "step" in spec:
            step = reader.number(f"{key}.step", spec["step"])
            if step <= 0.0:
                raise reader.fail(f"{key}.step", spec["step"], "a number > 0")
            span = (stop - start) / step
            if span + 1 > MAX_AXIS_CELLS:
                raise reader.fail(f"{key}.step", spec["step"], f"coarse enough for <= {MAX_AXIS_CELLS} values")
            # the 1e-9 lets a stop that lies on the grid in decimal (0 to 3 by 0.02) be included
            count = math.floor(span + 1e-9) + 1
            # start + k step, each as Python's float arithmetic gives it (k exact in float64)
            values = np.arange(count, dtype=np.float64)
            values *= step
            values += start
            recipe = (("start", start), ("stop", stop), ("step", step))
        else:
            num = reader.integer(f"{key}.num", spec["num"])
            if not 1 <= num <= MAX_AXIS_CELLS:
                raise reader.fail(f"{key}.num", num, f"an integer in [1, {MAX_AXIS_CELLS}]")
            if num > 1 and stop == start:
                raise JobError(f"{reader.source}: `{key}.stop` must be > `{key}.start` when `num` > 1 "
                               f"(got {stop!r} = {start!r})")
            values = np.linspace(start, stop, num)
            recipe = (("start", start), ("stop", stop), ("num", num))
        _round_to_12_digits(values)
    _check_axis_rule(reader, key, name, values)
    values.flags.writeable = False   # the Axis takes it as it is, without a copy
    return Axis(name, values, recipe)


def _round_to_12_digits(values: np.ndarray) -> None:
    """Round ``values`` in place to 12 significant digits, each as ``float(f"{v:.12g}")`` does (which
    drops the float noise of start + k step: 0.06000000000000001), a block at a time."""
    for start in range(0, values.size, JSON_BLOCK):
        block = values[start:start + JSON_BLOCK]
        block[:] = np.fromiter(map(float, map("{:.12g}".format, array.array("d", block.tobytes()))),
                               dtype=np.float64, count=block.size)


def _check_axis_rule(reader: _Reader, key: str, name: str, values: np.ndarray) -> None:
    """Every value of an axis obeys the rule of ``name``. The rules of the parameters are intervals
    (rocksweep.validation; tests/test_validation.py checks it), so an axis obeys its rule when its
    smallest and largest values do; the first value that breaks it is named."""
    if problem(name, float(values.min())) is None and problem(name, float(values.max())) is None:
        return
    for i, v in enumerate(values):
        expected = problem(name, float(v))
        if expected is not None:
            raise JobError(f"{reader.source}: `{key}` must hold only {expected} (got {float(v)!r} at [{i}])")


def stored_axis_values(name: str, stored: Any, source: str = "<atlas>") -> np.ndarray:
    """The values of the axis ``name`` as an atlas's ``rocksweep_job_canonical`` keeps it: a list
    (every atlas made before axes kept their recipe, and an axis given by its values), or a recipe
    (``Axis.stored``) whose values are made again as the parser makes them."""
    if isinstance(stored, dict):
        recipe = {k: v for k, v in stored.items() if k != "rows"}
        axis = _grid_axis(_Reader(source), name, recipe)
        rows = stored.get("rows")
        return axis.values if rows is None else axis.values[int(rows[0]):int(rows[1])]
    return np.asarray(stored, dtype=np.float64)


def _block(reader: _Reader, doc: dict[str, Any], psi_on_grid: bool) -> tuple[tuple[str, float], ...]:
    block = reader.table(doc, "block")
    reader.known(block, "block.", ("psi", "B", "H"))
    if psi_on_grid:
        if block:
            raise JobError(f"{reader.source}: `block` must be empty when `grid.psi` sweeps the slenderness "
                           f"(got {block!r})")
        return ()
    if "psi" in block:
        if "B" in block or "H" in block:
            raise reader.fail("block", block, "either `psi` or `B` and `H`, not both")
        return (("psi", reader.parameter("block.psi", "psi", block["psi"])),)
    if "B" in block and "H" in block:
        B = reader.number("block.B", block["B"])
        H = reader.number("block.H", block["H"])
        try:
            geometry = Block(B=B, H=H)
        except ValueError as err:
            raise JobError(f"{reader.source}: `block`: {err}") from None
        return (("B", B), ("H", H), ("psi", geometry.psi))
    if not block:  # the vocabulary's default block, as simulate's
        return (("psi", PAPER_PSI),)
    raise reader.fail("block", block, "a table with `psi` (rad) or `B` and `H` (m)")


def _settings(reader: _Reader, doc: dict[str, Any]) -> tuple[tuple[tuple[str, Any], ...], tuple[tuple[str, Any], ...]]:
    table = reader.table(doc, "settings")
    classifier_fields = {f.name: f for f in dataclasses.fields(ClassifySettings)}
    defaults = ClassifySettings()
    allowed = [name for name in classifier_fields if name != "lyapunov"] + list(RUN_SETTINGS)
    run: list[tuple[str, Any]] = []
    settings: list[tuple[str, Any]] = []
    for key, value in table.items():
        full = f"settings.{key}"
        if key == "lyapunov":
            raise JobError(f"{reader.source}: `{full}` is an output: set `output.lyapunov` (got {value!r})")
        if key in CLASSIFIER_CONTROLLED:
            raise JobError(f"{reader.source}: `{full}` is set by the classifier from `settings.transient` "
                           f"and `settings.window` (got {value!r})")
        if key in RUN_SETTINGS:
            setting = RUN_SETTINGS[key]
            checked = _typed(reader, full, value, setting.kind)
            expected = setting.check(checked)
            if expected is not None:
                raise reader.fail(full, value, expected)
            run.append((key, checked))
        elif key in classifier_fields:
            settings.append((key, _typed(reader, full, value, type(getattr(defaults, key)))))
        else:
            raise JobError(f"{reader.source}: unknown key `{full}`; expected one of: {', '.join(allowed)}")
    try:
        ClassifySettings(**dict(settings))
    except (TypeError, ValueError) as err:
        raise JobError(f"{reader.source}: `settings`: {err}") from None
    return tuple(run), tuple(settings)


def _typed(reader: _Reader, key: str, value: Any, kind: type) -> Any:
    if kind is bool:
        if not isinstance(value, bool):
            raise reader.fail(key, value, "true or false")
        return value
    if kind is int:
        return reader.integer(key, value)
    if kind is float:
        return reader.number(key, value)
    if kind is str:
        if not isinstance(value, str):
            raise reader.fail(key, value, "a string")
        return value
    if kind is type(None):  # a setting whose default is None: the classifier checks the value
        return value
    if isinstance(value, kind):
        return value
    raise reader.fail(key, value, f"of type {kind.__name__}")


def _robustness(reader: _Reader, doc: dict[str, Any], grid: dict[str, Any], fixed: dict[str, Any],
                axes: tuple[Axis, ...]) -> RobustnessSpec | None:
    table = reader.table(doc, "robustness")
    if "robustness" not in doc:
        return None
    reader.known(table, "robustness.", ("starts", "theta0", "dtheta0", "seed"))
    for name in ("theta0", "dtheta0"):
        if name in grid:
            raise JobError(f"{reader.source}: `grid.{name}` cannot be swept with `[robustness]`, whose extra starts "
                           f"set theta0 and dtheta0 (got the axis `grid.{name}`)")
    starts = reader.integer("robustness.starts", table.get("starts", 3))
    if not 1 <= starts <= MAX_ROBUSTNESS_STARTS:
        raise reader.fail("robustness.starts", starts, f"an integer in [1, {MAX_ROBUSTNESS_STARTS}]")
    seed = reader.integer("robustness.seed", table.get("seed", 0))
    if seed < 0:
        raise reader.fail("robustness.seed", seed, "an integer >= 0")
    psi_axis = next((a for a in axes if a.name == "psi"), None)
    psi_max = float(psi_axis.values.max()) if psi_axis is not None else (fixed.get("psi") or 0.0)
    box = []
    for name, default in zip(("theta0", "dtheta0"), DEFAULT_BOX):
        key = f"robustness.{name}"
        raw = table.get(name, list(default))
        if not isinstance(raw, list) or len(raw) != 2:
            raise reader.fail(key, raw, f"a range [min, max] of {name}")
        low, high = (reader.number(f"{key}[{i}]", v) for i, v in enumerate(raw))
        if low > high:
            raise reader.fail(key, raw, "a range [min, max] with min <= max")
        for i, v in enumerate((low, high)):
            expected = problem(name, v, psi_max or None)
            if expected is not None:
                raise reader.fail(f"{key}[{i}]", v, expected)
        box.append((low, high))
    return RobustnessSpec(starts=starts, theta0=box[0], dtheta0=box[1], seed=seed)


def _check_with_psi(reader: _Reader, axes: tuple[Axis, ...], fixed: dict[str, Any], run: tuple[tuple[str, Any], ...],
                    settings: tuple[tuple[str, Any], ...]) -> None:
    """The rules that tie an input to psi, at the job's largest psi (where they are strictest),
    and the run length the classifier will ask of simulate: what simulate would refuse in some
    cell is refused here, before any work starts."""
    grid = {axis.name: axis.values for axis in axes}
    psi_max = float(grid["psi"].max()) if "psi" in grid else fixed["psi"]
    where = f"the job's largest psi, {psi_max!r}" if "psi" in grid else f"psi = {psi_max!r}"
    # the value of largest magnitude, the first of two equal ones (as max(values, key=abs) gave)
    candidates = [(f"grid.{name}", name, float(grid[name][int(np.argmax(np.abs(grid[name])))])) if name in grid
                  else (f"parameters.{name}", name, fixed.get(name)) for name in ("theta0",)]
    candidates += [(f"settings.{name}", name, value) for name, value in run if RULES[name].needs_psi]
    for key, name, value in candidates:
        if value is not None and problem(name, value, psi_max) is not None:
            raise reader.fail(key, value, f"{RULES[name].expected}, at {where}")
    t_end = ClassifySettings(**dict(settings)).t_end
    if problem("t_end", t_end) is not None:
        raise reader.fail("settings.transient + settings.window", t_end, RULES["t_end"].expected)
    runs = classifier_run_problem(ClassifySettings(**dict(settings)))  # the classifier's later runs
    if runs is not None:
        raise reader.fail(f"settings.{runs[0]}", runs[1], runs[2])


def parse_job(text: str, source: str = "<job>", default_name: str = "job") -> JobSpec:
    """Validate the TOML ``text`` of a job; ``source`` names it in errors."""
    reader = _Reader(source)
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise JobError(f"{source}: not valid TOML: {err}") from None
    reader.known(doc, "", TOP_LEVEL_KEYS)

    version = doc.get("schema_version")
    if version != SCHEMA_VERSION or isinstance(version, bool):
        raise reader.fail("schema_version", version, f"{SCHEMA_VERSION}")
    name = doc.get("name", default_name)
    if not isinstance(name, str) or not name.strip():
        raise reader.fail("name", name, "a non-empty string")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise reader.fail("description", description, "a string")

    grid = reader.table(doc, "grid", required=True)
    if not grid:
        raise JobError(f"{source}: `[grid]` must have at least one axis; axes may be: {', '.join(PARAMETERS)}")
    reader.known(grid, "grid.", tuple(PARAMETERS))
    axes = tuple(_grid_axis(reader, axis_name, spec) for axis_name, spec in grid.items())
    n_cells = math.prod(axis.size for axis in axes)
    if n_cells > MAX_JOB_CELLS:
        raise reader.fail("grid", f"{n_cells} cells", f"at most {MAX_JOB_CELLS} cells")

    block = _block(reader, doc, psi_on_grid="psi" in grid)
    parameters = reader.table(doc, "parameters")
    reader.known(parameters, "parameters.", [p for p in PARAMETERS if p != "psi"])
    fixed: dict[str, float | None] = {}
    for key, value in parameters.items():
        if key in grid:
            raise JobError(f"{source}: `parameters.{key}` is also the axis `grid.{key}`: give it once "
                           f"(got {value!r})")
        if key == "e" and value == "housner":
            fixed["e"] = None
            continue
        fixed[key] = reader.parameter(f"parameters.{key}", key, value)
    for key in REQUIRED_PARAMETERS:
        if key not in fixed and key not in grid:
            raise JobError(f"{source}: give `parameters.{key}` or the axis `grid.{key}` (got neither)")
    for key, value in PARAMETER_DEFAULTS.items():
        if key not in fixed and key not in grid:
            fixed[key] = value
    psi = dict(block).get("psi")
    if psi is not None:
        fixed["psi"] = psi
    if "e" not in grid and fixed.get("e", None) is None:
        # docs/model.md §3: Housner's value when the job gives no e (it is negative for squat blocks)
        largest_psi = float(next(axis.values for axis in axes if axis.name == "psi").max()) if "psi" in grid else psi
        if largest_psi is not None and largest_psi > HOUSNER_PSI_LIMIT:
            raise reader.fail("grid.psi" if "psi" in grid else "block.psi", largest_psi,
                              f"at most {HOUSNER_PSI_LIMIT:.4f} rad where e is Housner's 1 - 1.5 sin^2 psi (it is "
                              f"negative above: B/H > sqrt 2), or give `parameters.e`")
        fixed["e"] = None if psi is None else housner_restitution(psi)

    run, settings = _settings(reader, doc)
    _check_with_psi(reader, axes, fixed, run, settings)
    robustness = _robustness(reader, doc, grid, fixed, axes)

    output = reader.table(doc, "output")
    reader.known(output, "output.", ("path", "lyapunov", "strobe_points"))
    path = output.get("path", f"out/{name}.nc")
    if not isinstance(path, str) or not path.strip():
        raise reader.fail("output.path", path, "a non-empty string")
    lyapunov = _typed(reader, "output.lyapunov", output.get("lyapunov", True), bool)
    strobe_points = reader.integer("output.strobe_points", output.get("strobe_points", 0))
    if not 0 <= strobe_points <= 100_000:
        raise reader.fail("output.strobe_points", strobe_points, "an integer in [0, 100000]")

    sweep = reader.table(doc, "sweep")
    reader.known(sweep, "sweep.", ("chunk_size", "flush_seconds", "max_cells"))
    chunk_size = sweep.get("chunk_size")
    if chunk_size is not None:
        chunk_size = reader.integer("sweep.chunk_size", chunk_size)
        if chunk_size < 1:
            raise reader.fail("sweep.chunk_size", chunk_size, "an integer >= 1")
    flush_seconds = reader.number("sweep.flush_seconds", sweep.get("flush_seconds", 5.0))
    if flush_seconds <= 0.0:
        raise reader.fail("sweep.flush_seconds", flush_seconds, "a number of seconds > 0")

    max_cells = sweep.get("max_cells")
    if max_cells is not None:
        max_cells = reader.integer("sweep.max_cells", max_cells)
        if max_cells < 1:
            raise reader.fail("sweep.max_cells", max_cells, "an integer >= 1")

    return JobSpec(
        schema_version=SCHEMA_VERSION, name=name, description=description, block=block,
        fixed=tuple(fixed.items()), axes=axes, run=run, settings=settings,
        output=OutputSpec(path=path, lyapunov=lyapunov, strobe_points=strobe_points),
        sweep=SweepSpec(chunk_size=chunk_size, flush_seconds=flush_seconds, max_cells=max_cells), text=text,
        source=source, robustness=robustness)


DEFAULT_JOB = "small.toml"   # package data: rocksweep/jobs/small.toml (jobs/small.toml, a copy, is tested equal)


def default_job_text() -> str:
    """The default job's TOML, read from the installed package (a wheel has no jobs/ folder)."""
    from importlib.resources import files

    return files("rocksweep").joinpath("jobs", DEFAULT_JOB).read_text(encoding="utf-8")


def load_job(path: str | Path | None = None) -> JobSpec:
    """Read and validate a job file; None gives the default job shipped with the package
    (``rocksweep/jobs/small.toml``, the same file as the repository's ``jobs/small.toml``)."""
    if path is None:
        return parse_job(default_job_text(), source="<default job small.toml>", default_name="small")
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise JobError(f"{path}: cannot read the job file: {err.strerror}") from None
    return parse_job(text, source=str(path), default_name=path.stem)


def job_from_mapping(document: dict[str, Any], source: str = "<generated job>") -> JobSpec:
    """Validate a job built in Python (e.g. by ``rocksweep bifurcation``): written as TOML, so
    that the atlas keeps the same job text a job file would give."""
    return parse_job(dumps_toml(document), source=source, default_name=str(document.get("name", "job")))


def dumps_toml(document: dict[str, Any]) -> str:
    """A small TOML writer for job documents: scalars, lists of numbers and one level of tables
    (inline tables for grid axes)."""
    lines: list[str] = []
    tables = []
    for key, value in document.items():
        if isinstance(value, dict):
            tables.append((key, value))
        else:
            lines.append(f"{key} = {_toml_value(value)}")
    for key, table in tables:
        lines.append("")
        lines.append(f"[{key}]")
        for sub, value in table.items():
            lines.append(f"{sub} = {_toml_value(value)}")
    return "\n".join(lines) + "\n"


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise JobError(f"cannot write the non-finite number {value!r} into a job")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {_toml_value(v)}" for k, v in value.items()) + " }"
    raise JobError(f"cannot write {value!r} of type {type(value).__name__} into a job")
