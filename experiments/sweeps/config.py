"""Sweep configs: a base experiment, what varies around it, and how many samples.

A sweep file (TOML)::

    name = "sim1_pp_mass"              # optional; default the file's stem
    base = "../paper/sim1_pp.toml"     # experiment config, relative to this file
    samples = 200                      # >= 1
    seed = 0                           # optional, default 0
    success_threshold = 1e-2           # optional: success is terminal_error <= this (rad)
    implementation = "fmu-cs"          # optional: default the base's [plant] implementation

    [vary]                             # each entry uniform within +- spread of nominal
    "plant.m2" = { relative = 0.10 }   # +-10 % of the nominal m2
    "plant.L1" = { absolute = 0.01 }   # +-0.01 m
    "task.q0" = { absolute = 0.02 }    # rad, drawn independently on every joint

    [disturbance]                      # optional, see ptlum.experiments.sweeps.disturbance
    torque = { std = 0.02, bandwidth_hz = 20 }

Every key is declared in :class:`ptlum.experiments.config.schema.SweepFile`.
Parameter paths: ``plant.m1 m2 L1 L2 J1 J2`` (the true plant's value; the controller
and the planner keep the nominal model), ``task.q0`` (the true initial angles; the
plan still starts from the nominal ``q0``) or one joint of it, ``task.q0.q1`` /
``task.q0.q2``. Angles take ``absolute`` only.

Draws are a pure function of (seed, sample index, column name): each drawn column
has its own random stream, so sample ``i`` is the same whichever samples run, in
whatever order, on whichever worker, and adding a varied parameter does not change
the draws of the others (common random numbers across sweeps with the same seed).
"""

from __future__ import annotations

import hashlib
import json
import os
import tomllib
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ptlum.errors import UsageError
from ptlum.plant import PARAMETER_UNITS, PlantParams

from ..config import ExperimentConfig, convert, load_config, read_toml
from ..config.schema import DEFAULT_THRESHOLD, VARY_PATHS, SweepFile
from .disturbance import TorqueNoise

__all__ = ["Variation", "Sample", "SweepConfig", "PARAMETER_PATHS", "DEFAULT_THRESHOLD",
           "load_sweep", "sweep_from_dict", "sample_rng", "example_sweep"]


#: Every path ``[vary]`` accepts.
PARAMETER_PATHS = VARY_PATHS
_DISTURBANCE_STREAM = "disturbance.torque"


def example_sweep(name: str) -> Path:
    """Path of one of the example sweeps shipped with ptlum (``experiments/sweeps``).

    Examples
    --------
    >>> example_sweep("sim1_pp_mass").name
    'sim1_pp_mass.toml'
    """
    path = Path(__file__).resolve().parent / f"{name}.toml"
    if not path.is_file():
        raise UsageError(f"no example sweep {name!r}")
    return path


def sample_rng(seed: int, index: int, stream: str) -> np.random.Generator:
    """The random generator of one named stream of one sample.

    Parameters
    ----------
    seed : int
        The sweep's seed.
    index : int
        The sample's index.
    stream : str
        A column name (``"plant.m2"``) or ``"disturbance.torque"``.

    Returns
    -------
    numpy.random.Generator

    Examples
    --------
    >>> a = sample_rng(0, 3, "plant.m2").random()
    >>> b = sample_rng(0, 3, "plant.m2").random()
    >>> a == b, a == sample_rng(0, 4, "plant.m2").random()
    (True, False)
    """
    # crc32 is stable across processes and Python versions (str hash() is salted).
    return np.random.default_rng([seed, index, zlib.crc32(stream.encode())])


@dataclass(frozen=True)
class Variation:
    """One ``[vary]`` entry, expanded to the table columns it draws.

    Attributes
    ----------
    path : str
        As written, e.g. ``"plant.m2"`` or ``"task.q0"``.
    kind : str
        ``"relative"`` (a fraction of nominal) or ``"absolute"`` (in the parameter's unit).
    spread : float
        Half-width of the uniform draw, >= 0, as given.
    columns : tuple of str
        Drawn columns: ``("plant.m2",)`` or ``("task.q0.q1", "task.q0.q2")``.
    nominals : tuple of float
        Nominal value of each column.
    unit : str
    """

    path: str
    kind: str
    spread: float
    columns: tuple[str, ...]
    nominals: tuple[float, ...]
    unit: str

    def half_width(self, nominal: float) -> float:
        """Half-width of the draw around ``nominal``, in the parameter's unit."""
        return self.spread * abs(nominal) if self.kind == "relative" else self.spread

    def perturbation(self, value: float, nominal: float) -> float:
        """``value - nominal`` as this entry measures it: a fraction of nominal or absolute."""
        return (value - nominal) / nominal if self.kind == "relative" else value - nominal


@dataclass(frozen=True)
class Sample:
    """One drawn sample: what the true plant and the true start are.

    Attributes
    ----------
    index : int
    values : tuple of (str, float)
        Each drawn column and its value (the table's drawn columns).
    plant : PlantParams
        The true plant.
    q0 : tuple of float
        The true initial angles (rad).
    disturbance : TorqueNoise or None
    seed : int
        The sweep's seed (the disturbance's stream is drawn from it on the worker).
    """

    index: int
    values: tuple[tuple[str, float], ...]
    plant: PlantParams
    q0: tuple[float, float]
    disturbance: TorqueNoise | None
    seed: int

    def disturbance_rng(self) -> np.random.Generator:
        """The generator of this sample's disturbance realisation."""
        return sample_rng(self.seed, self.index, _DISTURBANCE_STREAM)


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep.

    Attributes
    ----------
    name : str
    base : ExperimentConfig
        The nominal experiment: its model is the controller's and the planner's.
    samples : int
    seed : int
    vary : tuple of Variation
    disturbance : TorqueNoise or None
    success_threshold : float
    implementation : str
        Plant implementation the samples run on.
    source : str
        The sweep file's text.
    path : Path or None
    """

    name: str
    base: ExperimentConfig
    samples: int
    seed: int
    vary: tuple[Variation, ...]
    disturbance: TorqueNoise | None
    success_threshold: float = DEFAULT_THRESHOLD
    implementation: str = "native"
    source: str = field(default="", repr=False)
    path: Path | None = None

    @property
    def columns(self) -> tuple[str, ...]:
        """The drawn columns, in ``[vary]`` order."""
        return tuple(column for entry in self.vary for column in entry.columns)

    def draw(self, index: int) -> Sample:
        """Sample ``index``: deterministic in (seed, index).

        Parameters
        ----------
        index : int
            0 <= index (indices beyond ``samples`` are drawn the same way, which is how
            a sweep is extended).

        Returns
        -------
        Sample

        Examples
        --------
        >>> from ptlum.experiments.paper import paper_config
        >>> sweep = sweep_from_dict({"base": str(paper_config("sim1_pp")),
        ...                          "samples": 4, "vary": {"plant.m2": {"relative": 0.1}}})
        >>> sample = sweep.draw(2)
        >>> sample == sweep.draw(2), abs(sample.plant.m2 - 0.5) <= 0.05
        (True, True)
        """
        params = self.base.params.as_dict()
        q0 = list(self.base.q0)
        values = []
        for entry in self.vary:
            for column, nominal in zip(entry.columns, entry.nominals, strict=True):
                unit = sample_rng(self.seed, index, column).random()
                value = nominal + entry.half_width(nominal) * (2.0 * unit - 1.0)
                values.append((column, value))
                if column.startswith("plant."):
                    params[column.removeprefix("plant.")] = value
                else:
                    q0[int(column[-1]) - 1] = value
        return Sample(index=index, values=tuple(values), plant=PlantParams(**params),
                      q0=(q0[0], q0[1]), disturbance=self.disturbance, seed=self.seed)

    def identity(self) -> dict:
        """What makes two sweeps' rows interchangeable (everything but ``samples``).

        A results folder records it; ``--resume`` refuses a folder whose identity
        differs, naming the field. ``samples`` is left out: the draws of sample ``i``
        do not depend on it, so a sweep can be extended.
        """
        base = tomllib.loads(self.base.source) if self.base.source else {}
        return {
            "base": base,
            "seed": self.seed,
            "vary": [[e.path, e.kind, e.spread] for e in self.vary],
            "disturbance": (None if self.disturbance is None else
                            [self.disturbance.std, self.disturbance.bandwidth_hz]),
            "success_threshold": self.success_threshold,
            "implementation": self.implementation,
        }

    def fingerprint(self) -> str:
        """SHA-256 of :meth:`identity`."""
        text = json.dumps(self.identity(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()


def _variation(path: str, kind: str, spread: float, base: ExperimentConfig) -> Variation:
    name = f'vary."{path}"'
    if path.startswith("plant."):
        key = path.removeprefix("plant.")
        nominal = getattr(base.params, key)
        if kind == "absolute" and spread >= nominal:
            raise UsageError(f"{name}.absolute = {spread!r} would draw {key} <= 0 (nominal "
                             f"{nominal!r}); it must stay below {nominal!r}")
        return Variation(path, kind, spread, (path,), (nominal,), PARAMETER_UNITS[key])
    joints = (1, 2) if path == "task.q0" else (int(path[-1]),)
    return Variation(path, kind, spread, tuple(f"task.q0.q{j}" for j in joints),
                     tuple(base.q0[j - 1] for j in joints), "rad")


def _base_config(base: str, sweep_path: Path | None) -> ExperimentConfig:
    path = Path(base)
    if not path.is_absolute() and sweep_path is not None:
        path = sweep_path.parent / path
    if not path.is_file():
        raise UsageError(f"base config {path} does not exist")
    return load_config(path)


def sweep_from_dict(data: dict, *, source: str = "",
                    path: str | os.PathLike | None = None,
                    implementation: str | None = None,
                    samples: int | None = None) -> SweepConfig:
    """Validate a sweep given as nested mappings (as :mod:`tomllib` returns them).

    Parameters
    ----------
    data : dict
    source : str, optional
        The text it came from.
    path : path-like, optional
        The sweep file: ``base`` is relative to its folder (to the current directory
        without one), and its stem is the default name.
    implementation : str, optional
        Override the plant implementation (``--plant``).
    samples : int, optional
        Override the number of samples (``--samples``).

    Returns
    -------
    SweepConfig

    Raises
    ------
    UsageError
        Naming the first bad key (one line).

    Examples
    --------
    >>> from ptlum.experiments.paper import paper_config
    >>> sweep_from_dict({"base": str(paper_config("sim1_pp")), "samples": 0})
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: samples must be >= 1, got 0
    """
    from ptlum.fmu.foreign import check_plant_implementation

    spec = convert(data, SweepFile, "sweep")
    path = Path(path) if path is not None else None
    name = spec.name or (path.stem if path is not None else "sweep")
    base = _base_config(spec.base, path)
    # [vary] in the file's order: the table's columns follow it.
    given = [key for key in (data.get("vary") or {}) if key in VARY_PATHS]
    variations = []
    for key in given:
        spread = getattr(spec.vary, key.replace(".", "_"))
        kind = "relative" if spread.relative is not None else "absolute"
        variations.append(_variation(key, kind, getattr(spread, kind), base))
    noise = spec.disturbance.torque
    disturbance = None if noise is None else TorqueNoise(noise.std, noise.bandwidth_hz)
    step = base.simulation.step
    if disturbance is not None and disturbance.bandwidth_hz > 0.5 / step:
        raise UsageError(f"disturbance.torque.bandwidth_hz = {disturbance.bandwidth_hz:g} "
                         f"exceeds the Nyquist frequency of the base's step "
                         f"({0.5 / step:g} Hz)")
    if samples is not None and (isinstance(samples, bool) or not isinstance(samples, int)
                                or samples < 1):
        raise UsageError(f"--samples must be an integer >= 1, got {samples!r}")
    chosen = check_plant_implementation(implementation or spec.implementation
                                        or base.implementation)
    if chosen == "fmu":
        if base.foreign is None:
            raise UsageError(f'plant "fmu" needs a foreign FMU in the base config {spec.base} '
                             f'([plant] fmu and [plant.variables])')
        varied = [v for v in given if v.startswith("plant.")]
        if varied:
            raise UsageError(f'vary."{varied[0]}": a foreign FMU\'s physical parameters are its '
                             f"own ([plant.parameters]); a sweep on it may vary task.q0 and "
                             f"the disturbance only")
    return SweepConfig(name=name, base=base, samples=samples or spec.samples, seed=spec.seed,
                       vary=tuple(variations), disturbance=disturbance,
                       success_threshold=spec.success_threshold, implementation=chosen,
                       source=source, path=path)


def load_sweep(path: str | os.PathLike, implementation: str | None = None,
               samples: int | None = None) -> SweepConfig:
    """Read and validate a sweep file.

    Parameters
    ----------
    path : path-like
    implementation : str, optional
        Override the plant implementation.
    samples : int, optional
        Override the number of samples.

    Returns
    -------
    SweepConfig

    Raises
    ------
    UsageError
        One line naming the file and the culprit: unknown parameter path, negative
        spread, zero samples, missing base config, ...

    Examples
    --------
    >>> sweep = load_sweep(example_sweep("sim1_pp_mass"))
    >>> sweep.columns
    ('plant.m1', 'plant.m2')
    """
    text, data = read_toml(path, "sweep")
    try:
        return sweep_from_dict(data, source=text, path=path, implementation=implementation,
                               samples=samples)
    except UsageError as exc:
        raise UsageError(f"sweep {path}: {exc}") from None
