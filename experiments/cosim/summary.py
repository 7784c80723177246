"""A run's summary: where the arm is at tf and at the end, peaks, settling time.

The same function serves a finished co-simulation and a log read back from
disk (``ptlum inspect``), so the two summaries are equal by construction.
"""

from __future__ import annotations

import numpy as np

from ptlum.plant import System

__all__ = ["summarize", "settling_time", "SETTLE_ANGLE", "SETTLE_SPEED"]

#: Settled means |q - qd| below this on both joints (rad) ...
SETTLE_ANGLE = 1e-3
#: ... and |dq| below this on both joints (rad/s), from then on.
SETTLE_SPEED = 1e-2


def _sample(time: np.ndarray, state: np.ndarray, index: int) -> dict[str, float]:
    q1, q2, dq1, dq2 = (float(v) for v in state[index])
    return {"t": float(time[index]), "q1": q1, "q2": q2, "dq1": dq1, "dq2": dq2}


def settling_time(time, state, target) -> float | None:
    """First time after which |q - qd| < 1e-3 rad and |dq| < 1e-2 rad/s hold to the end.

    Parameters
    ----------
    time : ndarray, shape (T,)
    state : ndarray, shape (T, 4)
    target : array_like, shape (2,)

    Returns
    -------
    float or None
        None when the arm is not settled at the last sample.
    """
    state = np.asarray(state, dtype=float)
    within = np.all(np.abs(state[:, :2] - np.asarray(target, dtype=float)) < SETTLE_ANGLE, 1)
    within &= np.all(np.abs(state[:, 2:]) < SETTLE_SPEED, axis=1)
    outside = np.flatnonzero(~within)
    if outside.size == 0:
        return float(time[0])
    if outside[-1] == len(time) - 1:
        return None
    return float(time[outside[-1] + 1])


def summarize(time, state, tau, target, tf: float, system: System) -> dict:
    """Summarise a run from its sampled trajectory.

    Parameters
    ----------
    time : array_like, shape (T,)
        Communication points (s).
    state : array_like, shape (T, 4)
        [q1, q2, dq1, dq2] at each point.
    tau : array_like, shape (T, 2)
        Torques applied from each point on.
    target : array_like, shape (2,)
        [q1d, q2d] (rad).
    tf : float
        Planned motion time (s); the sample nearest to it is reported as ``at_tf``.
    system : System

    Returns
    -------
    dict
        ``at_tf`` and ``final`` ({t, q1, q2, dq1, dq2}), ``target``,
        ``terminal_error`` (h of the simulated motion at tf:
        |q_a - q_ad| + |q_p - q_pd| + |dq_p|), ``peak_abs_tau`` [2],
        ``peak_abs_dq`` [2], ``settling_time`` (s or None).

    Examples
    --------
    >>> import numpy as np
    >>> from ptlum.plant import System
    >>> t = np.array([0.0, 1.0]); x = np.array([[0, 0, 0, 0], [1, 2, 0, 0.0]])
    >>> summarize(t, x, np.zeros((2, 2)), [1, 2], 1.0, System.PENDUBOT)["settling_time"]
    1.0
    """
    time = np.asarray(time, dtype=float)
    state = np.asarray(state, dtype=float)
    tau = np.asarray(tau, dtype=float)
    target = np.asarray(target, dtype=float)
    k_tf = int(np.argmin(np.abs(time - tf)))
    a, p = system.active, system.passive
    at_tf = state[k_tf]
    terminal_error = (abs(at_tf[a] - target[a]) + abs(at_tf[p] - target[p])
                      + abs(at_tf[2 + p]))
    return {
        "at_tf": _sample(time, state, k_tf),
        "final": _sample(time, state, len(time) - 1),
        "target": target.tolist(),
        "terminal_error": float(terminal_error),
        "peak_abs_tau": np.max(np.abs(tau), axis=0).tolist(),
        "peak_abs_dq": np.max(np.abs(state[:, 2:]), axis=0).tolist(),
        "settling_time": settling_time(time, state, target),
    }
