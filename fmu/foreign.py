"""Any arm FMU as the plant: a foreign FMU driven through a signal mapping.

:class:`ForeignFMUPlant` has the interface of :class:`ptlum.fmu.FMUPlantCS`
(``reset``, ``step``, ``state``, ``time``, ``close``, ``with``) and runs an FMU that
ptlum did not build: FMI 2.0 or 3.0, detected from its model description,
Co-Simulation (the FMU's own solver) or, for FMI 2.0, Model Exchange integrated by
fmpy's CVODE. What each of ptlum's signals is in the FMU is the mapping of
:mod:`ptlum.fmu.mapping`, checked against the model description before the FMU is
loaded. After initialisation the plant reads the mapped outputs back and refuses
(:class:`InitialStateError`, a UsageError) an FMU whose initial state is not the one
asked for.

Examples
--------
Drive ptlum's own FMU as if it were foreign (identity names)::

    from ptlum.fmu import ensure_fmu
    from ptlum.fmu.mapping import parse_mapping
    mapping = parse_mapping({s: s for s in ("tau1", "tau2", "q1", "q2", "dq1", "dq2")},
                            parameters={"passive_joint": 2})
    with ForeignFMUPlant(ForeignFMU(ensure_fmu(), mapping), "pendubot") as arm:
        arm.reset((2.8, 1.9))
        x = arm.step(1e-3, [0.1, 0.0])      # -> [q1, q2, dq1, dq2] in rad, rad/s
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import weakref
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ptlum.errors import SimulationError, UsageError
from ptlum.plant.signals import DISTURBANCE_NAMES, STATE_NAMES, TORQUE_NAMES
from ptlum.plant.system import System, require_system

from .mapping import FMUMapping, MappingError, ResolvedMapping, resolve_mapping
from .plants import IMPLEMENTATIONS, NoInputs, check_implementation

__all__ = ["ForeignFMU", "ForeignFMUPlant", "InitialStateError", "FOREIGN", "MODES",
           "PLANT_IMPLEMENTATIONS", "check_plant_implementation"]

#: The implementation name of a foreign FMU plant (``[plant] implementation = "fmu"``).
FOREIGN = "fmu"
#: Every value of ``[plant] implementation``: ptlum's own plants and a foreign FMU.
PLANT_IMPLEMENTATIONS = IMPLEMENTATIONS + (FOREIGN,)
#: The interfaces a foreign FMU may be run through.
MODES = ("cs", "me")
_STATUS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")


class InitialStateError(UsageError):
    """The FMU's state after initialisation is not the initial state asked for."""


def check_plant_implementation(implementation) -> str:
    """``implementation`` if it is one of :data:`PLANT_IMPLEMENTATIONS`, else UsageError.

    Examples
    --------
    >>> check_plant_implementation("fmu")
    'fmu'
    """
    return check_implementation(implementation, PLANT_IMPLEMENTATIONS)


@dataclass(frozen=True)
class ForeignFMU:
    """A foreign FMU and how to drive it.

    Attributes
    ----------
    path : Path
        The FMU file.
    mapping : FMUMapping
    mode : {"cs", "me"}
        Co-Simulation (default) or Model Exchange.
    """

    path: Path
    mapping: FMUMapping
    mode: str = "cs"

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise UsageError(f"plant.mode must be one of 'cs', 'me', got {self.mode!r}")

    def resolve(self, system=None, path=None) -> ResolvedMapping:
        """The mapping held against the FMU (``path`` overrides :attr:`path`)."""
        return resolve_mapping(self.mapping, path or self.path, system, self.mode)


class _Release:
    """The instance, its library and its unpacked folder, released once on any path."""

    def __init__(self) -> None:
        self.fmu = None
        self.instantiated = False
        self.folder: str | None = None
        self.keep_alive: list = []

    def free_instance(self) -> None:
        fmu, instantiated, self.instantiated = self.fmu, self.instantiated, False
        if fmu is not None and instantiated:
            try:
                fmu.freeInstance()
            except Exception:  # noqa: BLE001 - a failing FMU must not block the release
                pass

    def __call__(self) -> None:
        try:
            self.free_instance()
            if self.fmu is not None:
                self.fmu.freeLibrary()
        finally:
            self.fmu = None
            self.keep_alive.clear()
            if self.folder is not None:
                shutil.rmtree(self.folder, ignore_errors=True)
                self.folder = None


class ForeignFMUPlant:
    """A foreign arm FMU behind the plant interface of :class:`ptlum.fmu.FMUPlantCS`.

    Parameters
    ----------
    spec : ForeignFMU
    system : System, str or None
        Which joint is passive: its commanded torque is sent as 0 (a disturbance goes
        to the mapped ``tauN_dist`` input).
    fmu_path : path-like, optional
        Load this file instead of ``spec.path`` (a sweep worker's copy).
    max_step : float, default 1e-3
        Model Exchange: largest CVODE step (s); Co-Simulation: unused (the FMU's
        solver is its own).
    rtol : float, default 1e-12
        Model Exchange: CVODE's relative tolerance (that of ptlum's fmu-me).

    Raises
    ------
    UsageError
        The mapping does not fit the FMU (see :func:`~ptlum.fmu.mapping.resolve_mapping`),
        the FMU cannot be loaded, or its initial state differs from the one asked for.
    SimulationError
        The FMU returns an error; the message carries what it logged.
    """

    implementation = FOREIGN

    def __init__(self, spec: ForeignFMU, system: System | str | None = None, *,
                 fmu_path: str | os.PathLike | None = None, max_step: float = 1e-3,
                 rtol: float = 1e-12):
        self.spec = spec
        self.system = require_system(system, type(self).__name__, optional=True)
        if not (max_step > 0.0 and math.isfinite(max_step)):
            raise ValueError(f"max_step must be finite and > 0, got {max_step!r}")
        self.max_step, self.rtol = float(max_step), float(rtol)
        self.fmu_path = Path(fmu_path if fmu_path is not None else spec.path)
        self._release = _Release()
        self._finalizer = weakref.finalize(self, self._release)
        self._messages: list[str] = []
        self._t = 0.0
        self._x = np.zeros(4)
        self._solver = None
        self._initialized = False
        try:
            self.resolved = spec.resolve(self.system, self.fmu_path)
            self._fmi3 = not self.resolved.fmi_version.startswith("2")
            if spec.mode == "me":
                self._check_model_exchange()
            self._open()
            self._inputs = {b.channel.signal: b for b in self.resolved.inputs}
            self.reset((0.0, 0.0), _check=False)
        except BaseException:
            self.close()
            raise

    # ------------------------------------------------------------ set-up
    def _check_model_exchange(self) -> None:
        r = self.resolved
        indicators = int(r.description.numberOfEventIndicators or 0)
        if indicators:
            raise MappingError(f"plant.mode = 'me': the FMU has {indicators} event "
                               f"indicators and ptlum's Model Exchange integration handles "
                               f"no events; use mode = 'cs'")
        if r.states < 1:
            raise MappingError("plant.mode = 'me': the FMU declares no continuous states")

    def _open(self) -> None:
        import fmpy

        release, r = self._release, self.resolved
        release.folder = tempfile.mkdtemp(prefix="ptlum-foreign-fmu-")
        try:
            fmpy.extract(str(self.fmu_path), release.folder)
        except Exception as exc:  # a zip that lists but does not unpack
            raise MappingError(f"cannot unpack the FMU {self.fmu_path}: {exc}") from None
        if self._fmi3 and self.spec.mode == "me":
            from fmpy.fmi3 import FMU3Model as kind
        elif self._fmi3:
            from fmpy.fmi3 import FMU3Slave as kind
        elif self.spec.mode == "me":
            from fmpy.fmi2 import FMU2Model as kind
        else:
            from fmpy.fmi2 import FMU2Slave as kind
        try:
            release.fmu = kind(guid=r.token, unzipDirectory=release.folder,
                               modelIdentifier=r.model_identifier, instanceName="ptlum")
        except Exception as exc:  # fmpy raises bare Exception for a binary it cannot load
            raise MappingError(f"cannot load the FMU {self.fmu_path}: "
                               f"{' '.join(str(exc).split())}") from None
        self._instantiate()

    def _instantiate(self) -> None:
        release, messages = self._release, self._messages

        def note(status, message) -> None:
            text = (message or b"").decode("utf-8", "replace").strip()
            label = _STATUS[status] if 0 <= status < len(_STATUS) else status
            if status > 0 and text:
                messages.append(f"[{label}] {' '.join(text.split())}")
                del messages[:-10]

        try:
            if self._fmi3:
                def callback(_env, status, _category, message):
                    note(status, message)

                release.fmu.instantiate(logMessage=callback, loggingOn=True)
                release.keep_alive.append(callback)
            else:
                from fmpy import calloc, free
                from fmpy.fmi2 import (
                    fmi2CallbackAllocateMemoryTYPE,
                    fmi2CallbackFreeMemoryTYPE,
                    fmi2CallbackFunctions,
                    fmi2CallbackLoggerTYPE,
                )

                callbacks = fmi2CallbackFunctions()
                callbacks.logger = fmi2CallbackLoggerTYPE(
                    lambda _env, _name, status, _category, message: note(status, message))
                callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
                callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
                release.keep_alive.append(callbacks)
                release.fmu.instantiate(callbacks=callbacks, loggingOn=True)
        except Exception:
            raise SimulationError(self._failure("instantiate")) from None
        release.instantiated = True

    # ------------------------------------------------------------ errors
    def _failure(self, function: str) -> str:
        logged = "; ".join(self._messages) or "the FMU logged no message"
        self._messages.clear()
        return f"fmu plant ({self.fmu_path.name}): {function} failed: {logged}"

    def _call(self, function: str, *args, **kwargs):
        fmu = self._release.fmu
        if fmu is None:
            raise SimulationError("the FMU plant is closed")
        try:
            return getattr(fmu, function)(*args, **kwargs)
        except SimulationError:
            raise
        except Exception as exc:  # FMICallException, or a ctypes error of a broken FMU
            name = getattr(exc, "function", function)
            raise SimulationError(self._failure(name)) from None

    def _setter(self, kind: str) -> str:
        if self._fmi3:
            return f"set{kind}"
        return {"Real": "setReal", "Integer": "setInteger", "Boolean": "setBoolean"}[kind]

    def _set(self, bounds, values) -> None:
        for bound, value in zip(bounds, values, strict=True):
            self._call(self._setter(bound.type), [bound.reference], [value])

    def _read_outputs(self) -> np.ndarray:
        values = []
        for bound in self.resolved.outputs:
            getter = f"get{bound.type}" if self._fmi3 else "getReal"
            values.append(bound.channel.from_fmu(self._call(getter, [bound.reference])[0]))
        return np.array(values, dtype=float)

    # --------------------------------------------------------- interface
    def reset(self, q0, dq0=(0.0, 0.0), t0: float = 0.0, *, _check: bool = True) -> None:
        """Initialise the FMU anew at the state [q0, dq0] (rad, rad/s) and time ``t0``.

        The FMU's parameters are set from ``[plant.parameters]``, the start variables
        from the state (converted through their mappings), then the FMU is
        initialised and its mapped outputs read back.

        Raises
        ------
        InitialStateError
            An output read back differs from the state asked for (beyond 1e-9
            relative): the message names the signal.
        """
        x = np.concatenate([np.asarray(q0, dtype=float), np.asarray(dq0, dtype=float)])
        if x.shape != (4,) or not np.all(np.isfinite(x)):
            raise ValueError(f"initial state must be 4 finite numbers, got {x.tolist()}")
        release = self._release
        if release.fmu is None:
            raise SimulationError("the FMU plant is closed")
        if self._initialized:
            # fmiReset, not a new instance: some exporters (pythonfmu) do not survive a
            # second instantiation in one library.
            self._solver = None
            self._initialized = False
            try:
                self._call("reset")
            except SimulationError:  # an FMU without a working fmiReset: a new instance
                release.free_instance()
                self._instantiate()
        r = self.resolved
        for _name, reference, kind, value in r.parameters:
            self._call(self._setter(kind), [reference], [value])
        wanted = dict(zip(STATE_NAMES, x, strict=True))
        self._set(r.start, [b.channel.to_fmu(wanted[b.channel.signal]) for b in r.start])
        self._zero_inputs()
        if self._fmi3:
            self._call("enterInitializationMode", startTime=float(t0))
        else:
            self._call("setupExperiment", startTime=float(t0))
            self._call("enterInitializationMode")
        self._call("exitInitializationMode")
        # An FMI 3.0 Co-Simulation instance without event mode (fmpy's default) is in Step
        # Mode once initialised; fmi3EnterStepMode is only for leaving Event Mode, and a
        # strict FMU (ptlum's own) refuses it there.
        if self.spec.mode == "me":
            self._enter_continuous_time(float(t0))
        self._initialized = True
        self._t = float(t0)
        self._x = self._read_outputs()
        if _check:
            for signal, got, asked in zip(STATE_NAMES, self._x, x, strict=True):
                if not abs(got - asked) <= 1e-9 * max(1.0, abs(asked)):
                    raise InitialStateError(
                        f"the FMU starts at {signal} = {got:.10g}, not the initial state's "
                        f"{asked:.10g}: map the variable that sets it in [plant.start] "
                        f"(plant.start.{signal})")

    def _zero_inputs(self) -> None:
        self._held = None
        self._set(self.resolved.inputs, [b.channel.to_fmu(0.0) for b in self.resolved.inputs])

    def _load_inputs(self, tau, tau_dist) -> tuple:
        applied = [float(tau[0]), float(tau[1])]
        if self.system is not None:
            applied[self.system.passive] = 0.0
        disturbance = (0.0, 0.0) if tau_dist is None else (float(tau_dist[0]),
                                                            float(tau_dist[1]))
        values = dict(zip(TORQUE_NAMES + DISTURBANCE_NAMES, (*applied, *disturbance),
                          strict=True))
        for signal, value in values.items():
            if signal not in self._inputs and value != 0.0:
                raise SimulationError(f"fmu plant: {signal} = {value:g} but the FMU has no "
                                      f"input mapped to {signal} ([plant.variables])")
        held = tuple(b.channel.to_fmu(values[b.channel.signal]) for b in self.resolved.inputs)
        self._set(self.resolved.inputs, held)
        return held

    def step(self, h: float, tau, tau_dist=None) -> np.ndarray:
        """Advance by ``h`` with ``tau`` (and an optional disturbance) held; return the state.

        Parameters
        ----------
        h : float
            Communication interval (s), > 0.
        tau : array_like, shape (2,)
            Commanded torque (N m); the passive joint's entry is sent as 0.
        tau_dist : array_like, shape (2,), optional
            External torque (N m), to the mapped ``tau1_dist`` / ``tau2_dist``.

        Returns
        -------
        ndarray, shape (4,)
            State [q1, q2, dq1, dq2] at ``time + h``, in ptlum's units.
        """
        if not (h > 0.0 and math.isfinite(h)):
            raise SimulationError(f"fmu plant: communication interval h must be finite and "
                                  f"> 0, got {h!r}")
        held = self._load_inputs(tau, tau_dist)
        if self.spec.mode == "me":
            self._integrate(h, held)
        elif self._fmi3:
            _event, terminate, early, _last = self._call("doStep", self._t, h)
            if terminate or early:
                why = "terminated" if terminate else "returned early"
                raise SimulationError(self._failure(f"fmi3DoStep at t = {self._t:g} ({why})"))
        else:
            self._call("doStep", self._t, h)
        self._t += h
        self._x = self._read_outputs()
        return self._x.copy()

    # ----------------------------------------------------- Model Exchange
    def _enter_continuous_time(self, t0: float) -> None:
        # The event iteration after initialisation: FMI 2.0 and 3.0 name it differently,
        # and FMI 3.0 leaves initialisation in event mode without being told.
        update, name = (("updateDiscreteStates", "fmi3UpdateDiscreteStates") if self._fmi3
                        else ("newDiscreteStates", "fmi2NewDiscreteStates"))
        while True:
            needed, terminate, *_ = self._call(update)
            if terminate:
                raise SimulationError(self._failure(f"{name} (terminate)"))
            if not needed:
                break
        self._call("enterContinuousTimeMode")
        from fmpy.sundials import CVodeSolver

        fmu, nx = self._release.fmu, self.resolved.states
        derivatives = (fmu.getContinuousStateDerivatives if self._fmi3
                       else fmu.getDerivatives)
        try:
            self._solver = CVodeSolver(
                nx=nx, nz=0, get_x=fmu.getContinuousStates, set_x=fmu.setContinuousStates,
                get_dx=derivatives, get_z=lambda pointer, n: 0,
                get_nominals=fmu.getNominalsOfContinuousStates, set_time=fmu.setTime,
                input=NoInputs(), startTime=t0, maxStep=self.max_step,
                relativeTolerance=self.rtol, maxNumSteps=1_000_000)
        except Exception as exc:
            raise SimulationError(self._failure(f"CVODE set-up ({exc})")) from None

    def _integrate(self, h: float, held: tuple) -> None:
        if held != self._held:
            self._solver.reset(self._t)  # a jump in the inputs: restart at this point
            self._held = held
        try:
            self._solver.step(self._t, self._t + h)
        except Exception as exc:
            raise SimulationError(self._failure(f"CVODE at t = {self._t:g} ({exc})")) from None
        self._call("setTime", self._t + h)
        _enter, terminate = self._call("completedIntegratorStep")
        if terminate:
            name = "fmi3" if self._fmi3 else "fmi2"
            raise SimulationError(self._failure(f"{name}CompletedIntegratorStep (terminate)"))

    # ------------------------------------------------------------ the rest
    @property
    def state(self) -> np.ndarray:
        """Current state [q1, q2, dq1, dq2] (rad, rad/s)."""
        return self._x.copy()

    @property
    def time(self) -> float:
        """Current simulation time (s)."""
        return self._t

    def close(self) -> None:
        """Free the FMU instance, unload its library and delete its unpacked copy."""
        self._solver = None
        self._finalizer()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"{type(self).__name__}({str(self.fmu_path)!r}, {self.system}, "
                f"mode={self.spec.mode!r})")
