"""The plant FMU behind the interface of :class:`ptlum.plant.NativePlant`.

:class:`FMUPlantCS` runs the FMU as Co-Simulation (its own RK4, the native
stepper's twin); :class:`FMUPlantME` runs it as Model Exchange, integrated by
fmpy's CVODE. Both take ``(system, params, max_step, fmu_path)`` (and the joints'
``friction=``, the FMU's parameters ``b1, b2, cf1, cf2``) and offer
``reset``, ``step``, ``state``, ``time``, ``close`` and the context-manager
protocol, so a co-simulation swaps plants by a config value
(``[plant] implementation = "native" | "fmu-cs" | "fmu-me"``, see :func:`make_plant`).
Both run the FMI 2.0 FMU by default and the FMI 3.0 one with ``fmi_version=3``:
what differs between the two versions (instantiation, function names and
signatures, the initialisation calls) is a *binding*, :class:`_FMI2Binding`
here and :class:`ptlum.fmu.plants3.FMI3Binding`; the plants themselves are
written once.

The per-step path calls the FMU's C functions directly, with value references
and ctypes buffers prepared once: fmpy's convenience wrappers build new ctypes
arrays on every call, which would cost more than the physics. Each instance
works on its own extracted copy of the FMU, freed (instance, library, folder)
by :meth:`close`, by the context manager, or at garbage collection, whichever
comes first, and also when construction fails half-way.

Why the module is long (about 760 lines): it is one concept, the FMU as a plant,
and the Co-Simulation and Model Exchange adapters share their loading, error
reporting, resource release and friction, which would otherwise be written twice
(the FMI 3.0 binding they switch to is apart, in :mod:`ptlum.fmu.plants3`).
"""

from __future__ import annotations

import collections
import ctypes
import functools
import math
import os
import shutil
import tempfile
import weakref
import zipfile
from ctypes import POINTER, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)

from ptlum.errors import SimulationError, UsageError
from ptlum.plant.friction import FRICTION_NAMES, Friction, require_friction
from ptlum.plant.params import PlantParams, require_params
from ptlum.plant.signals import DISTURBANCE_NAMES, PARAMETER_NAMES, STATE_NAMES, TORQUE_NAMES
from ptlum.plant.stepper import NativePlant
from ptlum.plant.system import System, require_system

from .build import MODEL_IDENTIFIER, check_fmi_version, ensure_fmu

__all__ = ["FMUPlantCS", "FMUPlantME", "make_plant", "check_implementation", "IMPLEMENTATIONS"]

#: The values of ``[plant] implementation``: the one list every check and choice uses.
IMPLEMENTATIONS = ("native", "fmu-cs", "fmu-me")

_STATUS_NAMES = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
_INPUT_NAMES = TORQUE_NAMES + DISTURBANCE_NAMES
# The Real parameters, in the order reset() writes them.
_PARAMETER_NAMES = PARAMETER_NAMES + ("max_step",) + FRICTION_NAMES
_FMI_WARNING = 1
_N_STATES = 4


@functools.lru_cache(maxsize=16)
def _describe(path: str, mtime_ns: int, size: int) -> tuple[str, int, dict[str, int]]:
    """GUID (FMI 3.0: instantiation token), FMI major version and value references
    of an FMU file (cached per file version)."""
    description = fmpy.read_model_description(path, validate=False)
    identifiers = {kind.modelIdentifier for kind in (description.coSimulation,
                                                      description.modelExchange) if kind}
    if identifiers != {MODEL_IDENTIFIER}:
        raise UsageError(f"{path} is not the ptlum plant FMU (model identifier "
                         f"{', '.join(sorted(identifiers)) or 'missing'}, expected "
                         f"{MODEL_IDENTIFIER})")
    references = {v.name: v.valueReference for v in description.modelVariables}
    needed = STATE_NAMES + _INPUT_NAMES + _PARAMETER_NAMES + ("passive_joint",)
    missing = [name for name in needed if name not in references]
    if missing:
        raise UsageError(f"{path} lacks the variables {', '.join(missing)}")
    return description.guid, int(description.fmiVersion.split(".")[0]), references


def _c_function(dll, name: str, *argtypes):
    # dll[name] is a fresh function object: setting its argtypes leaves fmpy's own
    # (cached by attribute access) untouched.
    function = dll[name]
    function.argtypes = argtypes
    function.restype = c_int
    return function


def _raw_function(dll, name: str):
    """A C function of the FMU without argtypes, for the per-step calls.

    Every argument it is ever given is a ctypes object made once when the plant is
    bound (or a ``c_double`` of the time), so ctypes passes each as it is, where
    ``argtypes`` would convert every argument through ``from_param`` on every call:
    for FMI 3.0's longer argument lists that conversion costs more than the call.
    The types are as fixed as ``argtypes`` would make them, since nothing else is
    ever passed.
    """
    function = dll[name]
    function.restype = c_int
    return function


def _closed(*_args):
    raise SimulationError("the FMU plant is closed")


class _Resources:
    """What one plant holds outside Python's heap; released once, on any path."""

    def __init__(self, free_instance: str) -> None:
        self.unzipdir: str | None = None
        self.fmu = None
        self.instantiated = False
        self.free_instance = free_instance  # the FMI function that frees an instance
        self.keep_alive: list = []      # ctypes callbacks the FMU may still call

    def release(self) -> None:
        fmu, self.fmu = self.fmu, None
        try:
            if fmu is not None:
                if self.instantiated:
                    getattr(fmu, self.free_instance)(fmu.component)
                    fmu.component = None
                fmu.freeLibrary()
        finally:
            self.keep_alive.clear()
            if self.unzipdir is not None:
                shutil.rmtree(self.unzipdir, ignore_errors=True)
                self.unzipdir = None


class _FMI2Binding:
    """What the plants do the FMI 2.0 way: classes, instantiation, names, signatures.

    A binding only prepares callables on the plant (``bind_*``) and runs the
    set-up sequences; the per-step code of the plants calls what it prepared.
    :class:`ptlum.fmu.plants3.FMI3Binding` is its FMI 3.0 twin.
    """

    fmi_version = 2
    slave_class, model_class = FMU2Slave, FMU2Model
    free_instance = "fmi2FreeInstance"
    instantiate_name = "fmi2Instantiate"
    set_real, get_real, set_integer = "fmi2SetReal", "fmi2GetReal", "fmi2SetInteger"
    do_step, set_time = "fmi2DoStep", "fmi2SetTime"
    completed_integrator_step = "fmi2CompletedIntegratorStep"
    flag_type = c_int               # fmi2Boolean

    @staticmethod
    def instantiate(fmu, messages, keep_alive: list) -> None:
        def log(_env, _instance, status, category, message):
            # The FMU escapes '%' so that the message needs no printf formatting.
            text = (message or b"").decode("utf-8", "replace").replace("%%", "%")
            messages.append(f"[{_status_label(status)}] {text}")

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(log)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        keep_alive.append(callbacks)
        fmu.instantiate(callbacks=callbacks, loggingOn=False)

    @staticmethod
    def bind(plant, dll, component) -> None:
        """Variable access: the per-step reads and writes with their buffers bound."""
        handle, four = c_void_p(component), c_size_t(4)
        plant._write_inputs = functools.partial(_raw_function(dll, "fmi2SetReal"), handle,
                                                plant._vr_inputs, four, plant._inputs)
        plant._read_states = functools.partial(_raw_function(dll, "fmi2GetReal"), handle,
                                               plant._vr_states, four, plant._out_pointer)
        # Set-up calls, with argtypes.
        plant._write_reals = functools.partial(
            _c_function(dll, "fmi2SetReal", c_void_p, POINTER(c_uint), c_size_t,
                        POINTER(c_double)), component)
        plant._write_integers = functools.partial(
            _c_function(dll, "fmi2SetInteger", c_void_p, POINTER(c_uint), c_size_t,
                        POINTER(c_int)), component)

    @staticmethod
    def bind_cs(plant, dll, component) -> None:
        do_step = _raw_function(dll, "fmi2DoStep")
        # flags[noSetFMUStatePriorToCurrentPoint]: indexed by the 0/1 (or bool) given.
        handle, flags = c_void_p(component), (c_int(0), c_int(1))

        def advance(t, h, no_set_prior):
            return do_step(handle, c_double(t), c_double(h), flags[no_set_prior])

        plant._advance = advance

    @staticmethod
    def bind_me(plant, dll) -> None:
        plant._set_time = _c_function(dll, "fmi2SetTime", c_void_p, c_double)
        plant._set_x = _c_function(dll, "fmi2SetContinuousStates", c_void_p, c_void_p, c_size_t)
        plant._get_x = _c_function(dll, "fmi2GetContinuousStates", c_void_p, c_void_p, c_size_t)
        plant._get_dx = _c_function(dll, "fmi2GetDerivatives", c_void_p, c_void_p, c_size_t)
        plant._get_nominals = _c_function(dll, "fmi2GetNominalsOfContinuousStates", c_void_p,
                                          c_void_p, c_size_t)
        plant._completed_step = _c_function(dll, "fmi2CompletedIntegratorStep", c_void_p, c_int,
                                            POINTER(c_int), POINTER(c_int))

    @staticmethod
    def initialize(plant, t0: float) -> None:
        plant._call("setupExperiment", None, t0)
        plant._call("enterInitializationMode")
        plant._call("exitInitializationMode")

    @staticmethod
    def settle_events(plant) -> None:
        """Model Exchange, after initialisation: event iteration until nothing is left."""
        event_info = fmi2EventInfo()
        event_info.newDiscreteStatesNeeded = 1
        while event_info.newDiscreteStatesNeeded:
            plant._call("fmi2NewDiscreteStates", plant._component, ctypes.byref(event_info))


def _status_label(status: int) -> str:
    return _STATUS_NAMES[status] if 0 <= status < len(_STATUS_NAMES) else str(status)


def _binding(fmi_version):
    if check_fmi_version(fmi_version) == 2:
        return _FMI2Binding
    # Imported on first use: FMI 2.0 users do not pay for fmpy.fmi3.
    from .plants3 import FMI3Binding

    return FMI3Binding


class _FMUPlant:
    """Shared machinery of the two FMU plants; see :class:`FMUPlantCS`."""

    implementation = "fmu"
    _interface = "slave"            # which of the binding's FMU classes: slave or model

    def __init__(self, system: System | str | None, params: PlantParams,
                 max_step: float = 1e-3, fmu_path: str | os.PathLike | None = None, *,
                 fmi_version: int = 2, friction: Friction | None = None):
        self.system = require_system(system, type(self).__name__, optional=True)
        self.params = require_params(params, type(self).__name__)
        #: The joints' friction, the FMU's b1, b2, cf1, cf2 (``NO_FRICTION`` when not given).
        self.friction = require_friction(friction, type(self).__name__)
        if not (max_step > 0.0 and math.isfinite(max_step)):
            raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
        self.max_step = float(max_step)
        self._api = _binding(fmi_version)
        #: The FMI version of the FMU this plant runs (2 or 3).
        self.fmi_version = self._api.fmi_version
        self._t = 0.0
        self._messages: collections.deque[str] = collections.deque(maxlen=20)
        self._resources = _Resources(self._api.free_instance)
        self._finalizer = weakref.finalize(self, self._resources.release)
        self._fmu_initialized = False
        try:
            self.fmu_path = self._locate(fmu_path)
            self._open()
            self.reset((0.0, 0.0))
        except BaseException:
            self.close()
            raise

    # ----------------------------------------------------------- set-up
    def _locate(self, fmu_path) -> Path:
        if fmu_path is None:
            return ensure_fmu(fmi_version=self.fmi_version)
        path = Path(fmu_path).expanduser().resolve()
        if not path.is_file():
            raise UsageError(f"FMU not found: {path} (build one with `ptlum fmu build "
                             f"--out {path}`)")
        return path

    def _open(self) -> None:
        stat = self.fmu_path.stat()
        try:
            guid, version, self._vr = _describe(str(self.fmu_path), stat.st_mtime_ns,
                                                stat.st_size)
        except Exception as exc:  # not a zip, no modelDescription.xml, not this model's
            raise UsageError(f"cannot load the FMU {self.fmu_path}: not a ptlum plant FMU "
                             f"({type(exc).__name__}: {exc})") from None
        if version != self.fmi_version:
            raise UsageError(f"{self.fmu_path} is an FMI {version}.0 FMU, but the plant was "
                             f"asked for FMI {self.fmi_version}.0 (fmi_version={version} "
                             "runs it)")
        res = self._resources
        res.unzipdir = tempfile.mkdtemp(prefix="ptlum-fmu-")
        try:
            with zipfile.ZipFile(self.fmu_path) as archive:
                members = [m for m in archive.namelist()
                           if m == "modelDescription.xml" or m.startswith("binaries/")]
                archive.extractall(res.unzipdir, members)
        except (OSError, zipfile.BadZipFile) as exc:
            raise UsageError(f"cannot unpack the FMU {self.fmu_path}: {exc}") from None
        fmu_class = getattr(self._api, f"{self._interface}_class")
        try:
            res.fmu = fmu_class(guid=guid, unzipDirectory=res.unzipdir,
                                modelIdentifier=MODEL_IDENTIFIER,
                                instanceName=f"ptlum-{self.implementation}")
        except Exception as exc:  # fmpy raises bare Exception for a missing/bad binary
            raise UsageError(f"cannot load the FMU {self.fmu_path}: {exc}") from None
        try:
            self._api.instantiate(res.fmu, self._messages, res.keep_alive)
        except Exception:
            raise SimulationError(self._failure(self._api.instantiate_name, None)) from None
        res.instantiated = True
        self._component = res.fmu.component
        self._bind(res.fmu.dll)

    def _bind(self, dll) -> None:
        vr = self._vr
        self._vr_inputs = (c_uint * 4)(*(vr[n] for n in _INPUT_NAMES))
        self._vr_states = (c_uint * 4)(*(vr[n] for n in STATE_NAMES))
        self._vr_parameters = (c_uint * len(_PARAMETER_NAMES))(*(vr[n] for n in
                                                                  _PARAMETER_NAMES))
        self._vr_passive = (c_uint * 1)(vr["passive_joint"])
        self._inputs = (c_double * 4)()
        self._out = np.zeros(_N_STATES)
        self._out_pointer = self._out.ctypes.data_as(POINTER(c_double))
        self._api.bind(self, dll, self._component)

    # ------------------------------------------------------------ errors
    def _failure(self, function: str, status: int | None) -> str:
        label = "" if status is None else f" ({_status_label(status)})"
        logged = "; ".join(self._messages) or "the FMU logged no message"
        self._messages.clear()
        return f"{self.implementation} plant: {function} failed{label}: {logged}"

    def _check(self, function: str, status: int) -> None:
        if status > _FMI_WARNING:
            raise SimulationError(self._failure(function, status))

    def _call(self, function: str, *args):
        """A set-up call through fmpy's wrappers (its result), a failure as a SimulationError."""
        try:
            return getattr(self._resources.fmu, function)(*args)
        except FMICallException as exc:
            raise SimulationError(self._failure(exc.function, exc.status)) from None

    # --------------------------------------------------------- interface
    def reset(self, q0, dq0=(0.0, 0.0), t0: float = 0.0) -> None:
        """Set the initial state (angles in rad, velocities in rad/s) and time.

        Parameters are (re)written to the FMU, which is then initialised anew.

        Parameters
        ----------
        q0 : array_like, shape (2,)
        dq0 : array_like, shape (2,), default (0, 0)
        t0 : float, default 0
        """
        x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ValueError(f"initial state must be 4 finite numbers, got {x.tolist()}")
        if self._resources.fmu is None:
            _closed()
        if self._fmu_initialized:
            self._call("reset")
            self._fmu_initialized = False
        p, f, api = self.params, self.friction, self._api
        n = len(_PARAMETER_NAMES)
        values = (c_double * n)(p.m1, p.m2, p.L1, p.L2, p.J1, p.J2, self.max_step,
                                f.b1, f.b2, f.cf1, f.cf2)
        self._check(f"{api.set_real}(parameters)", self._write_reals(self._vr_parameters, n,
                                                                     values))
        passive = (c_int * 1)(0 if self.system is None else self.system.passive_joint)
        self._check(f"{api.set_integer}(passive_joint)",
                    self._write_integers(self._vr_passive, 1, passive))
        start = (c_double * 4)(*x)
        self._check(f"{api.set_real}(start values)", self._write_reals(self._vr_states, 4,
                                                                       start))
        api.initialize(self, float(t0))
        self._fmu_initialized = True
        self._after_initialization(float(t0))
        self._check(f"{api.get_real}(states)", self._read_states())
        self._t = float(t0)

    def _after_initialization(self, t0: float) -> None:
        """Hook: what the interface type needs between initialisation and the first step."""

    def _load_inputs(self, tau, tau_dist) -> None:
        inputs = self._inputs
        inputs[0], inputs[1] = tau
        if tau_dist is None:
            inputs[2] = inputs[3] = 0.0
        else:
            inputs[2], inputs[3] = tau_dist

    @property
    def state(self) -> np.ndarray:
        """Current state [q1, q2, dq1, dq2]."""
        return self._out.copy()

    @property
    def time(self) -> float:
        """Current simulation time (s)."""
        return self._t

    def close(self) -> None:
        """Free the FMU instance, unload its library and delete its unpacked copy.

        Safe to call more than once; a closed plant's ``step`` raises SimulationError.
        """
        self._write_inputs = self._read_states = _closed
        self._write_reals = self._write_integers = _closed
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({self.params!r}, {self.system}, "
                f"max_step={self.max_step!r}, fmu_path={str(getattr(self, 'fmu_path', ''))!r}, "
                f"fmi_version={self.fmi_version}, friction={self.friction!r})")


class FMUPlantCS(_FMUPlant):
    """The plant FMU as Co-Simulation: the FMU's RK4 does the stepping.

    Same arithmetic as :class:`ptlum.plant.NativePlant` (``ceil(h / max_step)`` equal
    RK4 substeps per communication step, inputs held), so the two agree to rounding.

    Parameters
    ----------
    system : System, str or None
        Which joint is passive (``None``: fully actuated); sets ``passive_joint``.
    params : PlantParams
    max_step : float, default 1e-3
        The FMU's ``max_step``: largest internal RK4 step (s).
    fmu_path : path-like, optional
        The FMU to run; default :func:`ptlum.fmu.ensure_fmu` of ``fmi_version`` (built on
        first use).
    fmi_version : {2, 3}, default 2
        The FMI version of the FMU. Same model, same arithmetic: FMI 2.0 and FMI 3.0
        Co-Simulation give equal states, bit for bit.
    friction : Friction, optional
        Viscous and Coulomb friction of the joints, set as the FMU's parameters
        ``b1, b2, cf1, cf2`` (default: none). With or without it the states equal
        :class:`~ptlum.plant.NativePlant`'s with the same friction, bit for bit.

    Raises
    ------
    SimulationError
        When the FMU refuses a call (a bad input, a diverged state); the message
        carries what the FMU logged. ``reset`` makes the plant usable again.
    UnsupportedFMIVersionError
        ``fmi_version`` is neither 2 nor 3 (a ValueError and a UsageError).

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> with FMUPlantCS("pendubot", PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)) as arm:
    ...     arm.reset((2.8, 1.9))
    ...     arm.step(1e-3, [0.1, 5.0]).shape   # the passive joint's 5.0 is ignored
    (4,)
    >>> with FMUPlantCS("pendubot", PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267),
    ...                 fmi_version=3) as arm:
    ...     arm.fmi_version
    3
    """

    implementation = "fmu-cs"
    _interface = "slave"

    def _bind(self, dll) -> None:
        super()._bind(dll)
        self._api.bind_cs(self, dll, self._component)

    def step(self, h: float, tau, tau_dist=None) -> np.ndarray:
        """Advance by ``h`` with ``tau`` (and an optional disturbance) held; return the state.

        Parameters
        ----------
        h : float
            Communication interval (s), > 0.
        tau : array_like, shape (2,)
            Commanded torque (N m); the passive joint's entry is ignored.
        tau_dist : array_like, shape (2,), optional
            External disturbance torque (N m), acting on both joints.

        Returns
        -------
        ndarray, shape (4,)
            State [q1, q2, dq1, dq2] at ``time + h``.
        """
        self._load_inputs(tau, tau_dist)
        # The statuses are looked at only when bad: the labels cost nothing per step.
        status = self._write_inputs()
        if status > _FMI_WARNING:
            self._check(f"{self._api.set_real}(inputs)", status)
        status = self._advance(self._t, h, 1)
        if status > _FMI_WARNING:
            self._check(self._api.do_step, status)
        status = self._read_states()
        if status > _FMI_WARNING:
            self._check(f"{self._api.get_real}(states)", status)
        self._t += h
        return self._out.copy()

    def close(self) -> None:
        """Free the FMU instance, unload its library and delete its unpacked copy."""
        self._advance = _closed
        super().close()


class NoInputs:
    """The ``input`` object fmpy's CVodeSolver wants; the plant sets inputs itself."""

    @staticmethod
    def apply(time, *args, **kwargs):
        return None


class FMUPlantME(_FMUPlant):
    """The plant FMU as Model Exchange, integrated by fmpy's CVODE (BDF, tight tolerance).

    Inputs are held over each step as in Co-Simulation; a change of input is a
    discontinuity of the right-hand side, so the solver is restarted at that
    communication point (and only then).

    Parameters
    ----------
    system : System, str or None
    params : PlantParams
    max_step : float, default 1e-3
        Largest step CVODE may take (s).
    fmu_path : path-like, optional
    rtol : float, default 1e-12
        CVODE's relative tolerance; the absolute tolerance is ``rtol`` times the
        states' nominal value (1).
    fmi_version : {2, 3}, default 2
        The FMI version of the FMU; the same CVODE set-up either way.
    friction : Friction, optional
        Viscous and Coulomb friction of the joints (default: none), as for
        :class:`FMUPlantCS`.

    Examples
    --------
    >>> from ptlum.plant import PlantParams
    >>> with FMUPlantME("acrobot", PlantParams(1.0, 1.0, 1.0, 1.0, 0.0833, 0.0833)) as arm:
    ...     arm.reset((0.0, 0.0))
    ...     arm.step(1e-3, [0.0, 1.0]).shape
    (4,)
    """

    implementation = "fmu-me"
    _interface = "model"

    def __init__(self, system: System | str | None, params: PlantParams,
                 max_step: float = 1e-3, fmu_path: str | os.PathLike | None = None, *,
                 rtol: float = 1e-12, fmi_version: int = 2, friction: Friction | None = None):
        if not (0.0 < rtol < 1.0):
            raise ValueError(f"rtol must be in (0, 1), got {rtol!r}")
        self.rtol = float(rtol)
        self._solver = None
        super().__init__(system, params, max_step, fmu_path, fmi_version=fmi_version,
                         friction=friction)

    def _bind(self, dll) -> None:
        super()._bind(dll)
        self._api.bind_me(self, dll)
        flag = self._api.flag_type
        self._enter_event_mode = (flag(), flag())

    def _after_initialization(self, t0: float) -> None:
        self._api.settle_events(self)
        self._call("enterContinuousTimeMode")
        # One solver per instance: fmi2Reset keeps the component, and the first step
        # after a reset restarts CVODE from the new state (fmpy never frees a solver's
        # SUNDIALS context, so making one per reset would leak in long sweeps).
        if self._solver is None:
            self._solver = self._make_solver(t0)
        self._held = None       # inputs of the last step: unknown, so the first step restarts

    def _make_solver(self, t0: float):
        from fmpy.sundials import NV_DATA_S, CVodeSolver

        component = self._component
        errors = self._rhs_errors = []
        set_time, set_x, get_dx = self._set_time, self._set_x, self._get_dx
        get_x, get_nominals = self._get_x, self._get_nominals

        class _PlantCVode(CVodeSolver):
            # fmpy's right-hand side ignores the FMU's status; this one tells CVODE
            # that a step failed (1: recoverable, it retries smaller), and keeps why.
            def f(self, t, y, ydot, user_data):
                if (set_time(component, t) > _FMI_WARNING
                        or set_x(component, NV_DATA_S(y), _N_STATES) > _FMI_WARNING
                        or get_dx(component, NV_DATA_S(ydot), _N_STATES) > _FMI_WARNING):
                    errors.append(t)
                    return 1
                return 0

        def checked(function, name):
            def call(pointer, n):
                status = function(component, pointer, n)
                if status > _FMI_WARNING:
                    errors.append(name)
                return status
            return call

        try:
            return _PlantCVode(
                nx=_N_STATES, nz=0, get_x=checked(get_x, "fmi2GetContinuousStates"),
                set_x=checked(set_x, "fmi2SetContinuousStates"),
                get_dx=checked(get_dx, "fmi2GetDerivatives"),
                get_z=lambda pointer, n: 0,
                get_nominals=checked(get_nominals, "fmi2GetNominalsOfContinuousStates"),
                set_time=lambda t: set_time(component, t), input=NoInputs(), startTime=t0,
                maxStep=self.max_step, relativeTolerance=self.rtol, maxNumSteps=1_000_000)
        except Exception as exc:
            raise SimulationError(f"{self.implementation} plant: CVODE set-up failed: "
                                  f"{exc}") from None

    def step(self, h: float, tau, tau_dist=None) -> np.ndarray:
        """Advance by ``h`` with ``tau`` (and an optional disturbance) held; return the state.

        Parameters
        ----------
        h : float
            Communication interval (s), > 0.
        tau : array_like, shape (2,)
            Commanded torque (N m); the passive joint's entry is ignored.
        tau_dist : array_like, shape (2,), optional
            External disturbance torque (N m), acting on both joints.

        Returns
        -------
        ndarray, shape (4,)
            State [q1, q2, dq1, dq2] at ``time + h``.
        """
        if not (h > 0.0 and math.isfinite(h)):
            # CVODE would integrate backwards or forever; the FMU has no step to refuse.
            raise SimulationError(f"{self.implementation} plant: communication interval h "
                                  f"must be finite and > 0, got {h!r}")
        if self._solver is None:
            _closed()
        self._load_inputs(tau, tau_dist)
        component, api = self._component, self._api
        self._check(f"{api.set_real}(inputs)", self._write_inputs())
        held = tuple(self._inputs)
        if held != self._held:
            self._solver.reset(self._t)     # a jump in the inputs: restart at this point
            self._held = held
        t_end = self._t + h
        try:
            self._solver.step(self._t, t_end)
        except RuntimeError as exc:
            raise SimulationError(self._failure(f"CVODE ({exc})", None)) from None
        if self._rhs_errors:
            self._rhs_errors.clear()
            raise SimulationError(self._failure("CVODE's right-hand side", None))
        self._check(api.set_time, self._set_time(component, t_end))
        enter, terminate = self._enter_event_mode
        self._check(api.completed_integrator_step,
                    self._completed_step(component, 1, ctypes.byref(enter),
                                         ctypes.byref(terminate)))
        self._check(f"{api.get_real}(states)", self._read_states())
        self._t = t_end
        return self._out.copy()

    def close(self) -> None:
        """Drop the solver, then free the FMU as :meth:`FMUPlantCS.close` does."""
        self._solver = None
        self._set_time = self._set_x = self._get_x = self._get_dx = _closed
        self._get_nominals = self._completed_step = _closed
        super().close()


def check_implementation(implementation, choices=IMPLEMENTATIONS) -> str:
    """``implementation`` if it is one of ``choices`` (default ptlum's own plants), else
    UsageError naming it and the choices.

    Examples
    --------
    >>> check_implementation("fmu-sc")
    Traceback (most recent call last):
    ...
    ptlum.errors.UsageError: unknown plant implementation 'fmu-sc'; expected one of \
'native', 'fmu-cs', 'fmu-me'
    """
    if implementation not in choices:
        raise UsageError(f"unknown plant implementation {implementation!r}; expected one of "
                         f"{', '.join(repr(name) for name in choices)}")
    return implementation


def make_plant(system: System | str | None, params: PlantParams,
               implementation: str = "native", *, max_step: float = 1e-3,
               fmu_path: str | os.PathLike | None = None, fmi_version: int = 2,
               friction: Friction | None = None):
    """The plant for a config's ``[plant] implementation``.

    Parameters
    ----------
    system : System, str or None
        Which joint is passive (``None``: fully actuated).
    params : PlantParams
    implementation : {"native", "fmu-cs", "fmu-me"}, default "native"
    max_step : float, default 1e-3
        Largest internal step (s).
    fmu_path : path-like, optional
        FMU file for the FMU plants (default: :func:`ensure_fmu`); ignored by "native".
    fmi_version : {2, 3}, default 2
        FMI version of the FMU plants (``[plant] fmi_version``); checked, then ignored,
        by "native".
    friction : Friction, optional
        Viscous and Coulomb friction of the joints (default: none), the same law in
        all three plants.

    Returns
    -------
    NativePlant or FMUPlantCS or FMUPlantME
        All with ``reset``, ``step``, ``state``, ``time``, ``close`` and ``with``.

    Raises
    ------
    UsageError
        For an unknown implementation name.
    TypeError
        ``system`` or ``params`` of the wrong kind (e.g. given in the other order), or
        ``friction`` neither a Friction nor None.
    UnsupportedFMIVersionError
        ``fmi_version`` is neither 2 nor 3 (a ValueError and a UsageError).

    Examples
    --------
    >>> from ptlum.plant import Friction, PlantParams
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> with make_plant("pendubot", arm, "fmu-cs") as plant:
    ...     plant.implementation
    'fmu-cs'
    >>> make_plant("pendubot", arm, friction=Friction(b1=0.02, cf2=0.005)).friction.b
    (0.02, 0.0)
    """
    system = require_system(system, "make_plant", optional=True)
    params = require_params(params, "make_plant")
    friction = require_friction(friction, "make_plant")
    check_implementation(implementation)
    check_fmi_version(fmi_version)   # a typo in a config is an error even for "native"
    if implementation == "native":
        return NativePlant(system, params, max_step, friction)
    plant_class = FMUPlantCS if implementation == "fmu-cs" else FMUPlantME
    return plant_class(system, params, max_step, fmu_path, fmi_version=fmi_version,
                       friction=friction)
