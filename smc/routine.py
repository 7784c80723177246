"""The supervisor's work at every step, compiled (:func:`ptlum.smc.replan.supervisor_system`).

At each control step the supervisor adds the sample to its identifier, corrects and
predicts its observer, extends the line it fits to the passive joint at rest and tests the
held loop for oscillation; the rare work (a gain to solve, the model's refresh, a re-plan)
stays in Python. On Python floats and small arrays that routine cost about 30 us a step
of a replan run's 110-120, most of it in calls and conversions (the supervisor's update,
the observer's and the identifier's wrappers); here it is one call of about 3 us, in the
same arithmetic, so that every closed-loop result stays what it was, bit for bit.

The supervisor's state is one flat vector; :func:`step` is told where each part lies by
an integer array (:data:`LAYOUT_FIELDS`) and takes its constants by a float array
(:data:`CONSTANT_FIELDS`), so that a call checks a few arguments, not forty.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

from ptlum.plant.identification import add_sample
from ptlum.plant.observer import current, observe, velocity_gain
from ptlum.plant.stepper import compiled_cos, compiled_model_entries, compiled_sin

__all__ = ["step", "output", "rest_coordinate", "LAYOUT_FIELDS", "CONSTANT_FIELDS"]

#: The integer array's entries, in order: whether the line at rest is fitted, where the
#: identifier's memory starts and ends, the torque held, the primed flag, where the
#: observer's state starts (-1: none) and ends, the model's refresh (theta, friction,
#: identified), the sensors' delay taken, the line's sums, the coupling, the motion's start
#: time, length and passive target, the oscillation test's means, the passive and active
#: joints, the steps the oscillation must last and the most halvings of the hold.
LAYOUT_FIELDS = ("recovery", "memory", "memory_stop", "torque", "primed", "estimated",
                 "estimated_stop", "model", "delay", "rest", "coupling", "start", "tf",
                 "q_pd", "held", "passive", "active", "alternation_steps", "halvings_max")
#: The float array's entries: the step (s), the line's forgetting factor per step, the
#: targets of both joints (rad), the oscillation test's running-mean weight and bound.
CONSTANT_FIELDS = ("dt", "forget", "target1", "target2", "alternation_alpha", "alternation")
(_RECOVERY, _MEMORY, _MEMORY_STOP, _TORQUE, _PRIMED, _ESTIMATED, _ESTIMATED_STOP, _MODEL,
 _DELAY, _REST, _COUPLING, _START, _TF, _Q_PD, _HELD, _PASSIVE, _ACTIVE, _ALTERNATION_STEPS,
 _HALVINGS_MAX) = range(len(LAYOUT_FIELDS))
_DT, _FORGET, _TARGET1, _TARGET2, _ALTERNATION_ALPHA, _ALTERNATION = \
    range(len(CONSTANT_FIELDS))


@register_jitable
def rest_coordinate(q_passive, q_pd, coupling, q_active, target_active):
    """z of a state: where the passive joint stops (from its target) when the active one is
    brought to its target at rest (``docs/replanning.md``, "Recovery re-plans")."""
    return q_passive - q_pd + coupling * (q_active - target_active)


@numba.njit(cache=True)
def _fit_rest(x, t, u, at, constants):
    """Add z of the raw measurement to the line fitted at rest, from the motion's end on
    (the identifier's reason holds: the observer's estimate leans on the model). A new
    rest first takes the coupling M_pa / M_pp on target, of the controller's model."""
    dt = constants[_DT]
    end = x[at[_START]] + x[at[_TF]]
    if t < end - 0.5 * dt:
        return
    passive, active = at[_PASSIVE], at[_ACTIVE]
    rest, model, q_pd = at[_REST], at[_MODEL], x[at[_Q_PD]]
    targets = (constants[_TARGET1], constants[_TARGET2])
    if x[rest] == 0.0:
        q2 = q_pd if passive == 1 else targets[1]
        m11, m12, m22, _, _ = compiled_model_entries(
            (x[model], x[model + 1], x[model + 2]), q2, 0.0, 0.0, compiled_cos, compiled_sin)
        x[at[_COUPLING]] = m12 / (m22 if passive == 1 else m11)
    tau = t - end
    z = rest_coordinate(u[passive], q_pd, x[at[_COUPLING]], u[active], targets[active])
    forget = constants[_FORGET]
    for i, value in enumerate((1.0, tau, z, tau * tau, tau * z, z * z)):
        x[rest + i] = forget * x[rest + i] + value


@numba.njit(cache=True)
def _test_alternation(x, last, now, at, constants):
    """The held loop's oscillation test (``ptlum.smc.replan._ALTERNATION``): the running
    means with this step's commanded torque, and a halving of the hold's slope where
    they show it changing sign step after step, for a whole window, at an undiminished
    size.

    The streak: a transient (where a motion ends and the hold takes over behind a lagging
    actuator, k = 0.48) can alternate for a few steps with the means below the bound. The
    step's own product: after a halving that settled the loop the means still hold its
    decaying oscillation. (A whole window's streak also keeps two halvings a window
    apart: it starts again at each.)"""
    held, alpha, bound = at[_HELD], constants[_ALTERNATION_ALPHA], constants[_ALTERNATION]
    product, square, streak, halvings = x[held], x[held + 1], x[held + 2], x[held + 3]
    product += alpha * (now * last - product)
    square += alpha * (now * now - square)
    streak = streak + 1.0 if now * last < 0.0 else 0.0
    if (streak >= at[_ALTERNATION_STEPS] and halvings < at[_HALVINGS_MAX]
            and product < bound * square and now * last < bound * square):
        # The test starts again: the oscillation at the old slope is not evidence against
        # the new one.
        product, square, streak, halvings = 0.0, 0.0, 0.0, halvings + 1.0
    x[held], x[held + 1], x[held + 2], x[held + 3] = product, square, streak, halvings


@numba.njit(cache=True)
def _model_friction(x, model):
    """The controller's model's friction (b1, b2, cf1, cf2) for the observer's kernels; the
    empty array for none, as the Python side hands them."""
    values = x[model + 3:model + 7]
    if values[0] != 0.0 or values[1] != 0.0 or values[2] != 0.0 or values[3] != 0.0:
        return values.copy()
    return np.zeros(0)


@numba.njit(cache=True)
def step(x, t, u, square1, square2, variance_taken, at, constants, identifier, observer):
    """The supervisor's routine at step t, in place on its state ``x``, with the inputs
    ``u`` (the measured q1, q2, dq1, dq2, the torque applied from t on).

    ``square1, square2``: :meth:`ptlum.plant.identification.MomentumIdentifier.squares_of` of this
    sample; ``variance_taken``: what the observer's
    :meth:`~ptlum.plant.observer.KalmanObserver.refresh` returned (the caller runs it first);
    ``at`` and ``constants``: the arrays of :data:`LAYOUT_FIELDS` and
    :data:`CONSTANT_FIELDS`; ``identifier``: its
    :attr:`~ptlum.plant.identification.MomentumIdentifier.sample_constants`; ``observer``: its
    :attr:`~ptlum.plant.observer.KalmanObserver.step_constants` (ignored without one).
    """
    if at[_RECOVERY]:
        _fit_rest(x, t, u, at, constants)
    memory, stop, torque, primed = at[_MEMORY], at[_MEMORY_STOP], at[_TORQUE], at[_PRIMED]
    was_primed = x[primed] != 0.0
    if was_primed:
        (scale, q01, q02, starts, friction, bias_compensated, window, passive_ratio,
         lags) = identifier
        x[memory:stop] = add_sample(x[memory:stop], constants[_DT], u[0], u[1], u[2], u[3],
                                    x[torque], x[torque + 1], square1, square2, scale, q01,
                                    q02, starts, friction, bias_compensated, window,
                                    passive_ratio, lags)
    estimated, model = at[_ESTIMATED], at[_MODEL]
    if estimated >= 0:
        dt, nis_alpha, alpha, max_steps = observer
        s = x[estimated:at[_ESTIMATED_STOP]]
        observe(s, u[:4].copy(), u[4], u[5], x[model:model + 3], _model_friction(x, model),
                dt, nis_alpha, alpha, max_steps, variance_taken, int(x[at[_DELAY]]))
    active = at[_ACTIVE]
    if was_primed:
        _test_alternation(x, x[torque + active], u[4 + active], at, constants)
    x[torque], x[torque + 1] = u[4], u[5]
    x[primed] = 1.0


@numba.njit(cache=True)
def output(x, u, reference, q_p, dq_p, at, observer):
    """The supervisor's outputs at a step (:data:`ptlum.smc.replan.SUPERVISOR_OUTPUTS`),
    from its state ``x``, the measurement ``u`` (q1, q2, dq1, dq2: only the estimate
    depends on it), the tracked motion's ``reference`` row (q_a, dq_a, ddq_a) and planned
    passive ``q_p, dq_p`` (looked up by the caller), ``at`` (:data:`LAYOUT_FIELDS`) and
    the observer's :attr:`~ptlum.plant.observer.KalmanObserver.step_constants`.

    The estimate is corrected by this step's measurement: on the prediction alone the
    controller would act on the last step's disturbance one step late."""
    model, estimated, held = at[_MODEL], at[_ESTIMATED], at[_HELD]
    y = np.empty(19)
    y[0], y[1], y[2], y[3], y[4] = reference[0], reference[1], reference[2], q_p, dq_p
    y[5:12] = x[model:model + 7]                # theta (a, b, d), friction
    y[12] = 0.5 ** x[held + 3]                  # the hold's share: halved so many times
    y[14] = x[model + 7]                        # identified
    if estimated >= 0:
        dt, _, _, max_steps = observer
        s = x[estimated:at[_ESTIMATED_STOP]]
        y[13] = velocity_gain(s, at[_ACTIVE], dt)
        y[15:19] = current(s, u[:4].copy(), x[model:model + 3], _model_friction(x, model),
                           dt, max_steps)
    else:
        y[13] = 1.0
        y[15:19] = np.nan
    return y
