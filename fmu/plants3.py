"""The FMI 3.0 binding of the plant FMU: :class:`FMI3Binding`.

:class:`ptlum.fmu.FMUPlantCS` and :class:`ptlum.fmu.FMUPlantME` run the FMI 3.0
export of the plant (``build_fmu(fmi_version=3)``) when given ``fmi_version=3``;
this module is what they then do differently from FMI 2.0, and nothing else:
the fmpy classes, instantiation with a plain-text logger, the ``fmi3*``
functions with their signatures (``nValues`` after every value array; fmi3DoStep's
four output flags), ``fmi3EnterInitializationMode`` with the start time, and the
event iteration by ``fmi3UpdateDiscreteStates``. The per-step calls are bound
once, with their buffers, as for FMI 2.0 (:class:`ptlum.fmu.plants._FMI2Binding`).

Examples
--------
>>> from ptlum.fmu import FMUPlantCS
>>> from ptlum.plant import PlantParams
>>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
>>> with FMUPlantCS("pendubot", arm, fmi_version=3) as plant:
...     plant.reset((2.8, 1.9))
...     plant.step(1e-3, [0.1, 0.0]).shape
(4,)
"""

from __future__ import annotations

import functools
from ctypes import (
    POINTER,
    c_bool,
    c_double,
    c_int32,
    c_size_t,
    c_uint,
    c_void_p,
    pointer,
)

from fmpy.fmi3 import FMU3Model, FMU3Slave

from .plants import _c_function, _raw_function, _status_label

__all__ = ["FMI3Binding"]


class FMI3Binding:
    """What the plants do the FMI 3.0 way (the twin of ``plants._FMI2Binding``)."""

    fmi_version = 3
    slave_class, model_class = FMU3Slave, FMU3Model
    free_instance = "fmi3FreeInstance"
    instantiate_name = "fmi3Instantiate"
    set_real, get_real, set_integer = "fmi3SetFloat64", "fmi3GetFloat64", "fmi3SetInt32"
    do_step, set_time = "fmi3DoStep", "fmi3SetTime"
    completed_integrator_step = "fmi3CompletedIntegratorStep"
    flag_type = c_bool              # fmi3Boolean

    @staticmethod
    def instantiate(fmu, messages, keep_alive: list) -> None:
        def log(_env, status, category, message):
            # FMI 3.0's message is plain text: no '%' escaping to undo.
            text = (message or b"").decode("utf-8", "replace")
            messages.append(f"[{_status_label(status)}] {text}")

        # fmpy keeps the ctypes callback on the FMU object (fmu.logMessage).
        fmu.instantiate(loggingOn=False, logMessage=log)

    @staticmethod
    def bind(plant, dll, component) -> None:
        """Variable access: the per-step reads and writes with their buffers bound
        (without argtypes, as for FMI 2.0: see ``plants._raw_function``)."""
        real = (c_void_p, POINTER(c_uint), c_size_t, POINTER(c_double), c_size_t)
        set_real = _c_function(dll, "fmi3SetFloat64", *real)
        set_integer = _c_function(dll, "fmi3SetInt32", c_void_p, POINTER(c_uint), c_size_t,
                                  POINTER(c_int32), c_size_t)
        handle, four = c_void_p(component), c_size_t(4)
        plant._write_inputs = functools.partial(_raw_function(dll, "fmi3SetFloat64"), handle,
                                                plant._vr_inputs, four, plant._inputs, four)
        plant._read_states = functools.partial(_raw_function(dll, "fmi3GetFloat64"), handle,
                                               plant._vr_states, four, plant._out_pointer,
                                               four)
        # Set-up calls, with argtypes: every variable is a scalar, nValues = nvr.
        plant._write_reals = lambda vr, n, values: set_real(component, vr, n, values, n)
        plant._write_integers = lambda vr, n, values: set_integer(component, vr, n, values, n)

    @staticmethod
    def bind_cs(plant, dll, component) -> None:
        do_step = _raw_function(dll, "fmi3DoStep")
        handle, flags = c_void_p(component), (c_bool(False), c_bool(True))
        # The output flags are never set by this FMU (no event mode, no early return):
        # one set of pointers, made once, serves every step.
        event_needed, terminate, early = pointer(c_bool()), pointer(c_bool()), pointer(c_bool())
        last_time = pointer(c_double())

        def advance(t, h, no_set_prior):
            return do_step(handle, c_double(t), c_double(h), flags[no_set_prior],
                           event_needed, terminate, early, last_time)

        plant._advance = advance

    @staticmethod
    def bind_me(plant, dll) -> None:
        plant._set_time = _c_function(dll, "fmi3SetTime", c_void_p, c_double)
        plant._set_x = _c_function(dll, "fmi3SetContinuousStates", c_void_p, c_void_p, c_size_t)
        plant._get_x = _c_function(dll, "fmi3GetContinuousStates", c_void_p, c_void_p, c_size_t)
        plant._get_dx = _c_function(dll, "fmi3GetContinuousStateDerivatives", c_void_p,
                                    c_void_p, c_size_t)
        plant._get_nominals = _c_function(dll, "fmi3GetNominalsOfContinuousStates", c_void_p,
                                          c_void_p, c_size_t)
        plant._completed_step = _c_function(dll, "fmi3CompletedIntegratorStep", c_void_p,
                                            c_bool, POINTER(c_bool), POINTER(c_bool))

    @staticmethod
    def initialize(plant, t0: float) -> None:
        plant._call("enterInitializationMode", None, t0)
        plant._call("exitInitializationMode")

    @staticmethod
    def settle_events(plant) -> None:
        """Model Exchange, after initialisation: event iteration until nothing is left."""
        needs_update = True
        while needs_update:
            needs_update = plant._call("updateDiscreteStates")[0]
