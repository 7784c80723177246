"""How ptlum's signals map onto the variables of a foreign arm FMU, and the checks of it.

A mapping names, for each of ptlum's signals, the FMU variable that carries it:
inputs ``tau1``, ``tau2`` (the passive joint's may be absent), optional disturbance
inputs ``tau1_dist``, ``tau2_dist``, and outputs ``q1``, ``q2``, ``dq1``, ``dq2``. An
optional start table names the variables that set the initial state, and parameters
are FMU parameters set by name. An entry is a variable name or a table
``{name = "...", scale = s, offset = o}``: the value in ptlum's units (rad, rad/s,
N m) is ``s * (FMU value) + o``, in both directions.

**The unit rule.** When the FMU declares a unit for a mapped variable (its own
``unit`` or its declared type's), the unit must be of the signal's kind (angle, angular
velocity, torque: checked on the SI exponents of the unit's ``BaseUnit``, or on a few
well-known names, ``rad``, ``deg``, ``rad/s``, ``deg/s``, ``rpm``, ``N.m``, when the FMU
does not define them), and ``|scale|`` must equal the unit's factor to SI (relative
1e-9): a ``deg`` output needs ``scale = 0.0174532925...`` (or its negative, a sign
flip); the offset is free (a different zero angle). A unit ptlum cannot interpret is
refused unless the entry says ``check_unit = false``. A variable without a unit is not
checked.

:func:`parse_mapping` checks the tables' form (no FMU needed); :func:`resolve_mapping`
checks them against a model description and returns the value references.

Examples
--------
>>> m = parse_mapping({"tau1": "u", "q1": {"name": "phi1", "scale": 0.5}, "q2": "phi2",
...                    "dq1": "w1", "dq2": "w2"})
>>> m.channel("q1").from_fmu(4.0), m.channel("q1").to_fmu(2.0)
(2.0, 4.0)
>>> parse_mapping({"tau1": "u", "q1": "a", "q2": "b", "dq1": "c"})
Traceback (most recent call last):
...
ptlum.fmu.mapping.MappingError: plant.variables lacks the output dq2
"""

from __future__ import annotations

import difflib
import math
import zipfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from ptlum.errors import UsageError
from ptlum.plant.signals import DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES

__all__ = ["MappingError", "Channel", "FMUMapping", "Bound", "ResolvedMapping",
           "INPUT_SIGNALS", "OUTPUT_SIGNALS", "SIGNALS", "parse_mapping", "read_fmu",
           "resolve_mapping", "signal_kind", "suggest_variables", "inspect_fmu"]

INPUT_SIGNALS = TORQUE_NAMES + DISTURBANCE_NAMES
OUTPUT_SIGNALS = STATE_NAMES
SIGNALS = INPUT_SIGNALS + OUTPUT_SIGNALS
_ENTRY_KEYS = ("name", "scale", "offset", "check_unit")

#: SI exponents (kg, m, s, A, K, mol, cd, rad) of each kind of signal.
_KINDS = {"angle": (0, 0, 0, 0, 0, 0, 0, 1), "angular velocity": (0, 0, -1, 0, 0, 0, 0, 1),
          "torque": (1, 2, -2, 0, 0, 0, 0, 0)}
#: Units interpreted by name when the FMU does not define them: (kind, factor to SI).
_KNOWN_UNITS = {"rad": ("angle", 1.0), "deg": ("angle", math.pi / 180),
                "rad/s": ("angular velocity", 1.0), "deg/s": ("angular velocity", math.pi / 180),
                "rpm": ("angular velocity", math.pi / 30), "N.m": ("torque", 1.0),
                "Nm": ("torque", 1.0), "N*m": ("torque", 1.0), "N m": ("torque", 1.0)}
_REAL_TYPES = ("Real", "Float64", "Float32")
_INTEGER_TYPES = ("Integer", "Int8", "UInt8", "Int16", "UInt16", "Int32", "UInt32", "Int64",
                  "UInt64")


class MappingError(UsageError):
    """A mapping that cannot work: the message names the key or variable and why."""


def signal_kind(signal: str) -> str:
    """``"angle"``, ``"angular velocity"`` or ``"torque"``.

    Examples
    --------
    >>> signal_kind("dq2"), signal_kind("tau1_dist")
    ('angular velocity', 'torque')
    """
    if signal.startswith("tau"):
        return "torque"
    return "angular velocity" if signal.startswith("dq") else "angle"


@dataclass(frozen=True)
class Channel:
    """One signal carried by one FMU variable: ptlum value = scale * FMU value + offset.

    Attributes
    ----------
    signal : str
        ptlum's name (``q1``, ``tau2_dist``, ...).
    variable : str
        The FMU variable's name.
    scale, offset : float
    check_unit : bool
        Hold the scale to the FMU's declared unit (see the module's unit rule).
    key : str
        Where it was given (``plant.variables.q1``), for messages.
    """

    signal: str
    variable: str
    scale: float = 1.0
    offset: float = 0.0
    check_unit: bool = True
    key: str = ""

    def from_fmu(self, value: float) -> float:
        """The FMU's value in ptlum's units."""
        return self.scale * value + self.offset

    def to_fmu(self, value: float) -> float:
        """ptlum's value in the FMU's units."""
        return (value - self.offset) / self.scale


@dataclass(frozen=True)
class FMUMapping:
    """A parsed mapping: the signal channels, the start channels and the parameters.

    Attributes
    ----------
    variables : tuple of Channel
    start : tuple of Channel or None
        None: the mapped outputs' start values set the initial state.
    parameters : tuple of (str, value)
    """

    variables: tuple[Channel, ...]
    start: tuple[Channel, ...] | None = None
    parameters: tuple[tuple[str, float | int | bool], ...] = ()

    def channel(self, signal: str) -> Channel | None:
        """The channel of ``signal``, or None when it is not mapped."""
        return next((c for c in self.variables if c.signal == signal), None)


def _number(value) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _channel(signal: str, entry, key: str) -> Channel:
    if isinstance(entry, str):
        entry = {"name": entry}
    if not isinstance(entry, Mapping):
        raise MappingError(f"{key} must be a variable name or a table {{ name = \"...\", "
                           f"scale = S, offset = O }}, got {entry!r}")
    unknown = [k for k in entry if k not in _ENTRY_KEYS]
    if unknown:
        raise MappingError(f"unknown key {key}.{unknown[0]} (valid: {', '.join(_ENTRY_KEYS)})")
    name = entry.get("name")
    if not isinstance(name, str) or not name.strip():
        raise MappingError(f"{key}.name must be a non-empty string, got {name!r}")
    scale, offset = entry.get("scale", 1.0), entry.get("offset", 0.0)
    for part, value in (("scale", scale), ("offset", offset)):
        if not _number(value) or not math.isfinite(value):
            raise MappingError(f"{key}.{part} must be a finite number, got {value!r}")
    if scale == 0:
        raise MappingError(f"{key}.scale must not be 0")
    check = entry.get("check_unit", True)
    if not isinstance(check, bool):
        raise MappingError(f"{key}.check_unit must be true or false, got {check!r}")
    return Channel(signal, name, float(scale), float(offset), check, key)


def _table(value, key: str) -> Mapping:
    if not isinstance(value, Mapping):
        raise MappingError(f"{key} must be a table, got {value!r}")
    return value


def _unknown(word, valid, key: str) -> MappingError:
    close = difflib.get_close_matches(str(word), valid, n=1, cutoff=0.6)
    hint = f"; did you mean {key}.{close[0]}?" if close else ""
    return MappingError(f"unknown signal {key}.{word}{hint} (valid: {', '.join(valid)})")


def _channels(table, valid, key: str) -> tuple[Channel, ...]:
    channels = []
    for signal, entry in _table(table, key).items():
        if signal not in valid:
            raise _unknown(signal, valid, key)
        channels.append(_channel(signal, entry, f"{key}.{signal}"))
    return tuple(channels)


def parse_mapping(variables, start=None, parameters=None, *,
                  where: str = "plant") -> FMUMapping:
    """The mapping given as tables (as TOML parses them), its form checked.

    Parameters
    ----------
    variables : mapping
        ``[plant.variables]``: signal -> entry.
    start : mapping, optional
        ``[plant.start]``: state signal (q1, q2, dq1, dq2) -> entry.
    parameters : mapping, optional
        ``[plant.parameters]``: FMU parameter -> number or boolean.
    where : str, default "plant"
        The table's key path, for messages.

    Returns
    -------
    FMUMapping

    Raises
    ------
    MappingError
        One line naming the key: an unknown signal, a missing output, a bad entry.
    """
    key = f"{where}.variables"
    channels = _channels(variables, SIGNALS, key)
    for signal in OUTPUT_SIGNALS:
        if not any(c.signal == signal for c in channels):
            raise MappingError(f"{key} lacks the output {signal}")
    if not any(c.signal in TORQUE_NAMES for c in channels):
        raise MappingError(f"{key} maps neither tau1 nor tau2: the active joint needs its "
                           f"torque input")
    taken = {}
    for c in channels:
        if c.variable in taken:
            raise MappingError(f"{key}.{c.signal} and {key}.{taken[c.variable]} both map "
                               f"{c.variable!r}")
        taken[c.variable] = c.signal
    start_channels = None
    if start is not None:
        key = f"{where}.start"
        start_channels = _channels(start, STATE_NAMES, key)
    values = []
    key = f"{where}.parameters"
    for name, value in _table(parameters if parameters is not None else {}, key).items():
        if not (isinstance(value, bool) or _number(value) and math.isfinite(value)):
            raise MappingError(f"{key}.{name} must be a finite number or true/false, "
                               f"got {value!r}")
        values.append((str(name), value))
    return FMUMapping(channels, start_channels, tuple(values))


# ----------------------------------------------------------- the model description
@dataclass(frozen=True)
class Bound:
    """A channel with its FMU variable's value reference and type."""

    channel: Channel
    reference: int
    type: str


@dataclass(frozen=True)
class ResolvedMapping:
    """A mapping held against one FMU: what the plant needs to drive it.

    Attributes
    ----------
    fmi_version : str
        "2.0" or "3.x".
    model_identifier : str
    token : str
        FMI 2.0 guid or FMI 3.0 instantiationToken.
    mode : str
        "cs" or "me".
    inputs, outputs, start : tuple of Bound
    parameters : tuple of (name, reference, type, value)
    states : int
        Number of continuous states (Model Exchange).
    description : object
        fmpy's model description of the FMU (not compared).
    """

    fmi_version: str
    model_identifier: str
    token: str
    mode: str
    inputs: tuple[Bound, ...]
    outputs: tuple[Bound, ...]
    start: tuple[Bound, ...]
    parameters: tuple[tuple[str, int, str, object], ...] = ()
    states: int = 0
    description: object = field(default=None, repr=False, compare=False)


def read_fmu(path) -> tuple[object, list[str]]:
    """The model description of an FMU file and the names in its zip.

    Raises
    ------
    MappingError
        A missing file, not a zip, no or unreadable modelDescription.xml: one line.
    """
    import fmpy

    path = Path(path)
    if not path.is_file():
        raise MappingError(f"FMU not found: {path}")
    try:
        with zipfile.ZipFile(path) as archive:
            names = archive.namelist()
    except (OSError, zipfile.BadZipFile) as exc:
        raise MappingError(f"FMU {path}: not a valid FMU (zip) file ({exc})") from None
    if "modelDescription.xml" not in names:
        raise MappingError(f"FMU {path}: no modelDescription.xml in the archive")
    try:
        description = fmpy.read_model_description(str(path), validate=False)
    except Exception as exc:  # fmpy raises whatever the XML parser raises
        text = " ".join(str(exc).split())
        raise MappingError(f"FMU {path}: cannot read modelDescription.xml ({text})") from None
    return description, names


def _binary_folders(version: str) -> tuple[str, ...]:
    import fmpy

    return (fmpy.platform,) if version.startswith("2") else (fmpy.platform_tuple,)


def _check_binary(path, description, names, identifier: str) -> None:
    import fmpy

    suffix = {"linux": ".so", "darwin": ".dylib", "windows": ".dll"}[fmpy.system]
    folders = _binary_folders(description.fmiVersion)
    wanted = [f"binaries/{folder}/{identifier}{suffix}" for folder in folders]
    if not any(name in names for name in wanted):
        found = sorted({n.split("/")[1] for n in names
                        if n.startswith("binaries/") and n.count("/") >= 2 and n[9:]})
        raise MappingError(f"FMU {path} has no binary for this platform ({wanted[0]} missing; "
                           f"it has {', '.join(found) or 'no binaries'})")


def _unit_of(variable) -> str | None:
    unit = variable.unit
    if unit is None and variable.declaredType is not None:
        unit = getattr(variable.declaredType, "unit", None)
    return unit or None


def _unit_rule(unit: str, description) -> tuple[str | None, float, float] | None:
    """(kind or None, factor, offset) of a declared unit, or None if not interpretable."""
    for definition in description.unitDefinitions or ():
        if definition.name == unit and definition.baseUnit is not None:
            base = definition.baseUnit
            exponents = tuple(int(getattr(base, e) or 0)
                              for e in ("kg", "m", "s", "A", "K", "mol", "cd", "rad"))
            kind = next((k for k, v in _KINDS.items() if v == exponents), None)
            return kind, float(base.factor), float(base.offset)
    if unit in _KNOWN_UNITS:
        kind, factor = _KNOWN_UNITS[unit]
        return kind, factor, 0.0
    return None


def _check_unit(bound_channel: Channel, variable, description) -> None:
    unit = _unit_of(variable)
    if unit is None or not bound_channel.check_unit:
        return
    c, kind = bound_channel, signal_kind(bound_channel.signal)
    where = f"{c.key} -> {c.variable!r}"
    rule = _unit_rule(unit, description)
    if rule is None:
        raise MappingError(f"{where} has unit {unit!r}, which ptlum cannot interpret; set "
                           f"check_unit = false in the entry to map it unchecked")
    found, factor, offset = rule
    if found != kind:
        article = "an" if kind[0] == "a" else "a"
        raise MappingError(f"{where} has unit {unit!r} ({found or 'another quantity'}), but "
                           f"{c.signal} is {article} {kind}")
    if offset != 0.0:
        raise MappingError(f"{where} has unit {unit!r} with an offset ({offset:g}); ptlum "
                           f"maps only units that are a factor of SI")
    if not math.isclose(abs(c.scale), factor, rel_tol=1e-9):
        raise MappingError(f"{where} is in {unit!r} (1 {unit} = {factor:.10g} SI): "
                           f"{c.key}.scale must be {factor:.10g} (or {-factor:.10g}), "
                           f"got {c.scale:g}")


def _closest_variable(name: str, description) -> str:
    names = [v.name for v in description.modelVariables]
    close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _variable(description, name: str, key: str):
    for variable in description.modelVariables:
        if variable.name == name:
            return variable
    raise MappingError(f"{key}: the FMU has no variable {name!r}"
                       f"{_closest_variable(name, description)}")


def _settable_before_init(variable) -> bool:
    if variable.variability == "constant":
        return False
    if variable.causality in ("parameter", "input"):
        return True
    return variable.causality in ("output", "local") and variable.initial in ("exact", "approx")


def _bind_channel(description, c: Channel, role: str) -> Bound:
    variable = _variable(description, c.variable, c.key)
    where = f"{c.key} -> {c.variable!r}"
    if variable.type not in _REAL_TYPES:
        raise MappingError(f"{where} is of type {variable.type}; {c.signal} needs a real "
                           f"({'/'.join(_REAL_TYPES)}) variable")
    if variable.shape or variable.dimensions:
        raise MappingError(f"{where} is an array; ptlum maps scalar variables only")
    if role in ("input", "output"):  # an input must be an input, an output an output
        if variable.causality != role:
            raise MappingError(f"{where} has causality {variable.causality!r}; the {role} "
                               f"{c.signal} needs causality {role!r}")
        if variable.variability not in ("continuous", "discrete"):
            raise MappingError(f"{where} has variability {variable.variability!r}; the {role} "
                               f"{c.signal} needs 'continuous' or 'discrete'")
    elif not _settable_before_init(variable):
        raise MappingError(f"{where} (causality {variable.causality!r}, variability "
                           f"{variable.variability!r}, initial {variable.initial!r}) cannot "
                           f"be set before initialisation; the start of {c.signal} needs a "
                           f"parameter, an input or an output with initial 'exact'")
    _check_unit(c, variable, description)
    return Bound(c, variable.valueReference, variable.type)


def _bind_parameter(description, name: str, value, where: str) -> tuple[str, int, str, object]:
    key = f"{where}.parameters.{name}"
    variable = _variable(description, name, key)
    if variable.causality != "parameter" or variable.variability not in ("fixed", "tunable"):
        raise MappingError(f"{key}: {name!r} has causality {variable.causality!r} and "
                           f"variability {variable.variability!r}; only a fixed or tunable "
                           f"parameter can be set")
    kind = variable.type
    fits = (kind == "Boolean" and isinstance(value, bool)
            or kind in _INTEGER_TYPES and _number(value) and float(value).is_integer()
            or kind in _REAL_TYPES and _number(value))
    if not fits:
        raise MappingError(f"{key}: {name!r} is of type {kind}, got {value!r}")
    if kind in _INTEGER_TYPES:
        value = int(value)
    elif kind in _REAL_TYPES:
        value = float(value)
    return name, variable.valueReference, kind, value


def resolve_mapping(mapping: FMUMapping, path, system=None, mode: str = "cs", *,
                    where: str = "plant") -> ResolvedMapping:
    """Hold a mapping against the FMU at ``path``; its value references, or MappingError.

    Checks, before anything is simulated: the FMI version (2.0 or 3.0), the interface
    (``mode`` "cs" needs Co-Simulation, "me" Model Exchange), a binary for this
    platform, and for every entry the variable's existence, causality, variability,
    type and unit (the module's unit rule); the active joint's torque must be mapped.

    Parameters
    ----------
    mapping : FMUMapping
    path : path-like
    system : System, optional
        Which joint is passive; its torque may be left unmapped.
    mode : {"cs", "me"}
    where : str
        The config table's key path, for messages.

    Returns
    -------
    ResolvedMapping
    """
    description, names = read_fmu(path)
    version = str(description.fmiVersion)
    if not (version == "2.0" or version.startswith("3.")):
        raise MappingError(f"FMU {path} is FMI {version}; ptlum runs FMI 2.0 and 3.0")
    interface = description.coSimulation if mode == "cs" else description.modelExchange
    if interface is None:
        if mode == "me" and description.coSimulation is not None:
            raise MappingError(f"{where}.mode = 'me': FMU {path} is Co-Simulation only (no "
                               f"Model Exchange); use mode = 'cs'")
        raise MappingError(f"{where}.mode = {mode!r}: FMU {path} offers no "
                           f"{'Co-Simulation' if mode == 'cs' else 'Model Exchange'}")
    _check_binary(path, description, names, interface.modelIdentifier)
    if system is not None:
        from ptlum.plant.system import require_system

        system = require_system(system, "resolve_mapping")
        active = TORQUE_NAMES[1 - system.passive]
        if mapping.channel(active) is None:
            raise MappingError(f"{where}.variables lacks {active}, the torque of the active "
                               f"joint of the {system.value}")
    inputs = tuple(_bind_channel(description, c, "input") for c in mapping.variables
                   if c.signal in INPUT_SIGNALS)
    outputs = tuple(_bind_channel(description, mapping.channel(s), "output")
                    for s in OUTPUT_SIGNALS)
    start_channels = mapping.start if mapping.start is not None else ()
    start = tuple(_bind_channel(description, c, "start") for c in start_channels)
    if mapping.start is None:  # the mapped outputs' own start values, where settable
        start = tuple(b for b in outputs if _settable_before_init(
            _variable(description, b.channel.variable, b.channel.key)))
    parameters = tuple(_bind_parameter(description, name, value, where)
                       for name, value in mapping.parameters)
    token = description.guid if version == "2.0" else description.instantiationToken
    return ResolvedMapping(version, interface.modelIdentifier, token, mode, inputs, outputs,
                           start, parameters, int(description.numberOfContinuousStates or 0),
                           description)


def suggest_variables(description) -> dict[str, str]:
    """A guess at ``[plant.variables]`` from a model description's names and causalities.

    Real inputs go to tau1, tau2 (then tau1_dist, tau2_dist), real outputs to q1, q2,
    dq1, dq2, in the order the FMU declares them; a name equal to a signal's wins.

    Examples
    --------
    >>> from types import SimpleNamespace as V
    >>> md = V(modelVariables=[V(name="w", causality="output", type="Real"),
    ...                        V(name="q1", causality="output", type="Real"),
    ...                        V(name="u", causality="input", type="Real")])
    >>> suggest_variables(md)
    {'tau1': 'u', 'q1': 'q1', 'q2': 'w'}
    """
    found: dict[str, str] = {}
    pools = {"input": [s for s in INPUT_SIGNALS], "output": list(OUTPUT_SIGNALS)}
    candidates = [v for v in description.modelVariables
                  if v.causality in pools and v.type in _REAL_TYPES]
    for v in candidates:
        if v.name in pools[v.causality]:
            found[v.name] = v.name
            pools[v.causality].remove(v.name)
    for v in candidates:
        if v.name not in found.values() and pools[v.causality]:
            found[pools[v.causality].pop(0)] = v.name
    return {s: found[s] for s in SIGNALS if s in found}


def inspect_fmu(path) -> str:
    """What ``ptlum fmu inspect`` prints: the FMU's variables and a suggested mapping.

    One line per variable (name, causality, variability, type, unit, start), then a
    ``[plant.variables]`` table guessed by :func:`suggest_variables`, to be checked
    and completed by hand (scales for units other than rad, rad/s, N m).

    Parameters
    ----------
    path : path-like

    Returns
    -------
    str

    Raises
    ------
    MappingError
        A missing or unreadable FMU, in one line.
    """
    description, names = read_fmu(path)
    kinds = [name for name, kind in (("Co-Simulation", description.coSimulation),
                                     ("Model Exchange", description.modelExchange)) if kind]
    header = ("name", "causality", "variability", "type", "unit", "start")
    rows = [header] + [(v.name, v.causality or "", v.variability or "", v.type or "",
                        _unit_of(v) or "", "" if v.start is None else str(v.start))
                       for v in description.modelVariables]
    widths = [max(len(row[i]) for row in rows) for i in range(len(header))]
    lines = [f"{Path(path).name}: FMI {description.fmiVersion}, {description.modelName}, "
             f"{' and '.join(kinds) or 'no interface'}"]
    lines += ["  " + "  ".join(cell.ljust(w) for cell, w in zip(row, widths, strict=True)).rstrip()
              for row in rows]
    lines += ["", "# suggested mapping: check it, and give { name = ..., scale = ... } for "
              "units other than rad, rad/s, N m", "[plant]", 'implementation = "fmu"',
              f'fmu = "{Path(path).name}"', "[plant.variables]"]
    by_name = {v.name: v for v in description.modelVariables}
    for signal, name in suggest_variables(description).items():
        rule = _unit_rule(_unit_of(by_name[name]) or "rad", description)
        factor = rule[1] if rule is not None else 1.0
        entry = (f'"{name}"' if factor == 1.0
                 else f'{{ name = "{name}", scale = {factor!r} }}')
        lines.append(f"{signal} = {entry}")
    return "\n".join(lines)
