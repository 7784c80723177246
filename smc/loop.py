"""The closed loop as one python-control system: reference, controller and plant."""

from __future__ import annotations

from typing import TYPE_CHECKING

from ptlum.plant import STATE_NAMES, TORQUE_NAMES

from .iosys import OUTPUT_NAMES, REFERENCE_NAMES
from .reference import Reference, reference_system

if TYPE_CHECKING:
    import control

__all__ = ["closed_loop_system"]


def closed_loop_system(plant: control.NonlinearIOSystem,
                       controller: control.NonlinearIOSystem,
                       reference: Reference | control.NonlinearIOSystem, *,
                       name: str = "closed_loop") -> control.InterconnectedSystem:
    """Wire reference -> controller -> plant -> controller into one system, no inputs.

    Every signal is connected by name, so nothing is left dangling and
    python-control warns about nothing: the reference drives the controller's
    ``q_a_ref, dq_a_ref, ddq_a_ref``, the plant's ``q1 .. dq2`` are the
    controller's measurements, and its ``tau1, tau2`` drive the plant.

    Parameters
    ----------
    plant : control.NonlinearIOSystem
        Inputs ``tau1, tau2``, outputs ``q1, q2, dq1, dq2``
        (:func:`ptlum.plant.plant_system`, or any system with those signals).
    controller : control.NonlinearIOSystem
        :func:`ptlum.smc.controller_system`, or any system with its signals.
    reference : Reference or control.NonlinearIOSystem
        A :class:`Reference` (wrapped by :func:`reference_system`) or a source with
        outputs ``q_a_ref, dq_a_ref, ddq_a_ref``.
    name : str, default "closed_loop"

    Returns
    -------
    control.InterconnectedSystem
        States: the plant's. Outputs ``q1, q2, dq1, dq2`` (the plant) and
        ``tau1, tau2, S, e, de`` (the controller).

    Examples
    --------
    >>> import numpy as np, control
    >>> from ptlum.plant import PlantParams, plant_system
    >>> from ptlum.smc import Reference, SMCGains, controller_system
    >>> arm = PlantParams(0.2, 0.5, 0.5, 0.8, 0.0042, 0.0267)
    >>> table3 = [1.428, 0.86, 0.01, 1.206, -2.67, -2.211, 0.742, 2.005, 1.804]
    >>> loop = closed_loop_system(
    ...     plant_system("pendubot", arm),
    ...     controller_system("pendubot", arm, SMCGains(0.2, 1.0, 1.3, 0.01)),
    ...     Reference("pendubot", table3, 3.0, (2.8, 1.9)))
    >>> loop.output_labels[:2], loop.nstates
    (['q1', 'q2'], 4)
    >>> response = control.input_output_response(loop, np.linspace(0, 0.1, 11), 0.0,
    ...                                          [2.8, 1.9, 0.0, 0.0])
    """
    if isinstance(reference, Reference):
        reference = reference_system(reference)
    p, c, r = plant.name, controller.name, reference.name
    connections = [[f"{c}.{n}", f"{r}.{n}"] for n in REFERENCE_NAMES]
    connections += [[f"{c}.{n}", f"{p}.{n}"] for n in STATE_NAMES]
    connections += [[f"{p}.{n}", f"{c}.{n}"] for n in TORQUE_NAMES]
    outlist = [f"{p}.{n}" for n in STATE_NAMES] + [f"{c}.{n}" for n in OUTPUT_NAMES]
    import control  # here, not at the top: its import takes 2.4 s (ptlum.plant's docstring)

    return control.interconnect(
        [reference, controller, plant], connections=connections, inplist=[],
        outlist=outlist, outputs=list(STATE_NAMES + OUTPUT_NAMES), name=name)
