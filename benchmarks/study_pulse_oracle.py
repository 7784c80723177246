"""What physics allows after the robustness benchmark's pulses on the Pendubot: an
optimal-control oracle, not limited to the re-plans' motion family
(docs/replanning.md, "What physics allows after a push").

`study_pulse_feasibility.py` asks whether the re-plans' search, within their family,
lands a pushed arm. This study asks whether any torque history within tau_max does. It
transcribes the landing as a direct multiple-shooting problem (casadi and ipopt: the
active torque piecewise constant on N intervals, each integrated by RK4 with M substeps,
the pulses sampled at the stage times) that minimises the peak |tau_a|, and checks every
answer by re-integrating its torque with scipy's DOP853 (rtol 1e-10, ptlum's own
forward dynamics, the pulses continuous in time): an answer counts only if that lands
within 1e-3 rad and rad/s, ten times tighter than the benchmark's success test. Where it
does not, the problem is solved again with twice, then four times the substeps. Studies:

``speeds``
    From the target at rest with the passive elbow moving at dq2 = v: the least time to
    land at rest within tau_max (T free), for each v.
``after-elbow``
    For each pulse profile: from the target at rest with dq2 the jump the elbow's last
    pulse gives at rest (impulse / d), in the time left after that pulse ends (centre
    plus 2 sigma); later shoulder pulses left out.
``semi-causal``
    For each profile: the arm at the target at rest when the elbow's last pulse starts
    (centre less 2 sigma); that pulse and every later one known from then on.
``non-causal``
    For each profile: from the start at rest, every pulse known in advance, over the
    whole 8 s. An upper bound on any controller's perturbation score. Its peak is the
    first start's that lands within tau_max, not the least.
``solve-time``
    What the search would cost in a loop: from the target at rest with the elbow at v
    (``--speeds``, default 0.6,1.2), the least peak to land in 1.5 and 2 s, with 24 and
    40 intervals; one solve from a straight line, then one from its solution with the
    state moved (0.01 rad, 0.02 rad/s) and 0.1 s less, as a re-solve 0.1 s later would.
    The peak is not held to tau_max.

A "feasible" verdict is a proof (a verified trajectory); "no" is not: the problem is
nonconvex and only a few starts are tried (a linear guess, a zero-torque rollout and
``--random`` smooth random torques; for ``non-causal`` first the landing without
pulses). Needs the ``oracle`` extra (casadi)::

    .venv/bin/pip install -e ".[oracle]"
    .venv/bin/python benchmarks/study_pulse_oracle.py speeds [--case sim1_pp]
    .venv/bin/python benchmarks/study_pulse_oracle.py after-elbow|semi-causal|non-causal \\
        [--case sim1_pp] [--profiles 0-49] [--random 2]
    .venv/bin/python benchmarks/study_pulse_oracle.py solve-time [--case sim1_pp]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

# One BLAS thread (ipopt's MUMPS and numpy): timings that do not depend on the machine's
# other work.
for _name in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS"):
    os.environ.setdefault(_name, "1")

import numpy as np  # noqa: E402

#: What a verified landing must reach when re-integrated (rad, rad/s).
VERIFIED = 1e-3
#: What the transcription's own RK4 roll-out of a solution must reach to be re-integrated.
ROLLED = 1e-4
_IPOPT = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.max_iter": 500,
          "ipopt.tol": 1e-8, "ipopt.constr_viol_tol": 1e-9, "ipopt.acceptable_tol": 1e-6,
          "ipopt.acceptable_iter": 10, "ipopt.mu_strategy": "adaptive"}


class Landing:
    """One transcription (arm, N, M, objective), reused across states, pulses and starts.

    ``peak``: the least peak |tau_a| that lands in a given T. ``time``: the least T that
    lands with |tau_a| <= bound."""

    def __init__(self, coefficients, n: int, m: int, objective: str, bound: float):
        import casadi as ca

        self.n, self.m, self.objective = n, m, objective
        step = _interval(ca, coefficients, m)
        self.roll = step.mapaccum("roll", n)
        opti = ca.Opti()
        x, u = opti.variable(4, n + 1), opti.variable(1, n)
        self.x0, self.xf = opti.parameter(4), opti.parameter(4)
        self.pulses = opti.parameter(2, n * (2 * m + 1))
        if objective == "peak":
            self.horizon = opti.parameter()
            self.peak = opti.variable()
            opti.minimize(self.peak + 1e-4 * ca.sumsqr(u) / n / bound)
            opti.subject_to(opti.bounded(-self.peak, ca.vec(u), self.peak))
        else:
            self.horizon = opti.variable()
            opti.minimize(self.horizon + 1e-6 * ca.sumsqr(u) / n / bound ** 2)
            opti.subject_to(opti.bounded(-bound, ca.vec(u), bound))
            opti.subject_to(opti.bounded(0.05, self.horizon, 20.0))
        h = self.horizon / (n * m)
        opti.subject_to(x[:, 0] == self.x0)
        opti.subject_to(x[:, n] == self.xf)
        opti.subject_to(x[:, 1:] == step.map(n)(x[:, :-1], u, h, self.pulses))
        opti.subject_to(opti.bounded(-60, ca.vec(x[2:, :]), 60))   # keeps ipopt off spins
        opti.solver("ipopt", _IPOPT)
        self.opti, self.x, self.u = opti, x, u

    def solve(self, x0, xf, horizon, pulses, x_guess, u_guess):
        """(states, torques, T, landed by its own RK4) from one start."""
        o = self.opti
        o.set_value(self.x0, x0)
        o.set_value(self.xf, xf)
        o.set_value(self.pulses, pulses)
        o.set_initial(self.x, x_guess)
        o.set_initial(self.u, np.reshape(u_guess, (1, -1)))
        if self.objective == "peak":
            o.set_value(self.horizon, horizon)
            o.set_initial(self.peak, max(float(np.abs(u_guess).max()), 0.1))
        else:
            o.set_initial(self.horizon, horizon)
        try:
            o.solve()
            value = o.value
        except RuntimeError:
            value = o.debug.value
        x, u = np.asarray(value(self.x)), np.atleast_1d(np.asarray(value(self.u))).ravel()
        t = float(value(self.horizon))
        h = t / (self.n * self.m)
        end = np.asarray(self.roll(x0, u.reshape(1, -1), h * np.ones((1, self.n)),
                                   pulses))[:, -1]
        return x, u, t, _miss(end, xf) <= ROLLED


def _interval(ca, coefficients, m: int):
    """x_{k+1} = F(x_k, u_k, h, D_k): RK4 over m substeps of h, D_k (2, 2m + 1) the pulses
    at the stage times t_k + j h / 2 (M and H from ptlum.plant.dynamics.model_entries,
    evaluated on casadi's symbols)."""
    from ptlum.plant.dynamics import model_entries

    def f(x, tau1, tau2):
        m11, m12, m22, h1, h2 = model_entries(coefficients, x[1], x[2], x[3], ca.cos, ca.sin)
        r1, r2 = tau1 - h1, tau2 - h2
        det = m11 * m22 - m12 * m12
        return ca.vertcat(x[2], x[3], (m22 * r1 - m12 * r2) / det,
                          (m11 * r2 - m12 * r1) / det)

    x, u, h = ca.SX.sym("x", 4), ca.SX.sym("u"), ca.SX.sym("h")
    pulses = ca.SX.sym("D", 2, 2 * m + 1)
    y = x
    for k in range(m):
        j = 2 * k
        k1 = f(y, u + pulses[0, j], pulses[1, j])
        k2 = f(y + h / 2 * k1, u + pulses[0, j + 1], pulses[1, j + 1])
        k3 = f(y + h / 2 * k2, u + pulses[0, j + 1], pulses[1, j + 1])
        k4 = f(y + h * k3, u + pulses[0, j + 2], pulses[1, j + 2])
        y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("F", [x, u, h, pulses], [y])


def _straight(x0, xf, n: int) -> np.ndarray:
    """The states on the straight line from x0 to xf at the n + 1 nodes: a start."""
    s = np.linspace(0.0, 1.0, n + 1)
    return np.outer(x0, 1 - s) + np.outer(xf, s)


def _no_pulses(n: int, m: int) -> np.ndarray:
    """The stage pulses of a problem without any (n intervals of m substeps)."""
    return np.zeros((2, n * (2 * m + 1)))


def _miss(end, xf) -> float:
    return float(np.abs(np.asarray(end) - np.asarray(xf)).max())


def _pushed(pulses):
    """The pulses as the benchmark's plant applies them (Imperfections.pulse_torque)."""
    from ptlum.plant.imperfect import Imperfections

    return Imperfections(pulses=tuple(pulses))


def _stage_pulses(pulses, horizon, n, m, t0):
    j = np.arange(2 * m + 1)[None, :]
    t = t0 + np.arange(n)[:, None] * (horizon / n) + j * horizon / (n * m) / 2
    return _pushed(pulses).pulse_profile(t.ravel()).T


def _rhs(params, pulses):
    """d/dt (q, dq) under a held active torque and the pulses: f(t, y, torque)."""
    from ptlum.plant.dynamics import forward_dynamics

    pushed = _pushed(pulses)

    def f(t, y, torque):
        tau = np.array([torque, 0.0]) + pushed.pulse_torque(t)
        return np.concatenate([y[2:], forward_dynamics(params, y[:2], y[2:], tau)])
    return f


def _reintegrated(params, x0, u, horizon, pulses, t0):
    """The end state of the torques ``u`` re-integrated by DOP853, interval by interval."""
    from scipy.integrate import solve_ivp

    f = _rhs(params, pulses)
    x = np.array(x0, dtype=float)
    width = horizon / len(u)
    for k, torque in enumerate(u):
        x = solve_ivp(f, (t0 + k * width, t0 + (k + 1) * width), x, method="DOP853",
                      args=(float(torque),), rtol=1e-10, atol=1e-12, max_step=1e-3).y[:, -1]
    return x


def _rollout(params, x0, u, horizon, pulses, m, t0):
    """States at the interval ends of an RK4 roll-out of ``u`` (a start's states)."""
    f = _rhs(params, pulses)
    h, t, x = horizon / (len(u) * m), t0, np.array(x0, dtype=float)
    states = [x]
    for torque in u:
        for _ in range(m):
            k1 = f(t, x, torque)
            k2 = f(t + h / 2, x + h / 2 * k1, torque)
            k3 = f(t + h / 2, x + h / 2 * k2, torque)
            x = np.clip(np.nan_to_num(x + h / 6 * (k1 + 2 * k2 + 2 * k3 + f(t + h, x + h * k3,
                                                                            torque))),
                        -50.0, 50.0)
            t += h
        states.append(x)
    return np.array(states).T


class Oracle:
    """The least peak found to land one arm from x0 to xf in a horizon, verified."""

    def __init__(self, params, bound: float, n: int, max_substep: float, starts: int,
                 seed: int):
        from ptlum.plant.dynamics import inertia_coefficients

        self.params, self.bound, self.n = params, bound, n
        self.max_substep, self.starts = max_substep, starts
        self.coefficients = inertia_coefficients(params)
        self.rng = np.random.default_rng(seed)
        self._landings: dict = {}

    def landing(self, m: int, objective: str = "peak") -> Landing:
        key = (m, objective)
        if key not in self._landings:
            self._landings[key] = Landing(self.coefficients, self.n, m, objective, self.bound)
        return self._landings[key]

    def least_peak(self, x0, xf, horizon, pulses=(), t0=0.0, first_within=False,
                   starts=()):
        """(peak, verification miss) of the best verified landing, or (None, None).
        ``first_within``: stop at the first start that lands within the bound (whether
        the arm can land, not how gently: the 8 s problems cost up to a minute a start).
        ``starts``: (states, torques) tried first."""
        n = self.n
        m = self.substeps(horizon)
        blend = np.clip((np.linspace(0.0, 1.0, n + 1) - 0.3) / 0.7, 0.0, 1.0)
        guesses = [*starts, (_straight(x0, xf, n), np.zeros(n))]
        for k in range(self.starts + 1):
            u = np.zeros(n) if k == 0 else self._smooth_random()
            rolled = _rollout(self.params, x0, u, horizon, pulses, m, t0)
            guesses.append((rolled * (1 - blend) + np.outer(xf, blend), u))
        best = None
        for x_guess, u_guess in guesses:
            x, u, _, landed = self.landing(m).solve(
                x0, xf, horizon, _stage_pulses(pulses, horizon, n, m, t0), x_guess, u_guess)
            if landed and (best is None or np.abs(u).max() < np.abs(best[1]).max()):
                best = (x, u)
                if first_within and np.abs(u).max() <= self.bound:
                    break
        if best is None:
            return None, None
        x, u = best
        for level in range(3):        # more substeps while the re-integration misses
            miss = _miss(_reintegrated(self.params, x0, u, horizon, pulses, t0), xf)
            if miss <= VERIFIED:
                return float(np.abs(u).max()), miss
            if level == 2:
                break
            m *= 2
            x, u, _, landed = self.landing(m).solve(
                x0, xf, horizon, _stage_pulses(pulses, horizon, n, m, t0), x, u)
            if not landed:
                break
        return None, None

    def substeps(self, horizon: float) -> int:
        """RK4 substeps per interval: none longer than ``max_substep``."""
        return max(2, math.ceil(horizon / self.n / self.max_substep))

    def from_line(self, x0, xf, horizon, m: int):
        """One least-peak solve without pulses, from the straight line and zero torque,
        with ``m`` substeps: (states, torques, T, landed by its own RK4)."""
        return self.landing(m).solve(x0, xf, horizon, _no_pulses(self.n, m),
                                     _straight(x0, xf, self.n), np.zeros(self.n))

    def unpushed(self, x0, xf, horizon):
        """The least-peak landing without pulses from a linear start, as (states,
        torques): the non-causal study's first start (the plan the pulses disturb)."""
        x, u, _, _ = self.from_line(x0, xf, horizon, self.substeps(horizon))
        return x, u

    def least_time(self, x0, xf, horizons):
        """The least T (s) found that lands within the bound, warm-started from the
        least-peak landings of ``horizons``, and its verification miss."""
        m = self.substeps(max(horizons))
        still = _no_pulses(self.n, m)
        found = []
        for horizon in horizons:
            x, u, _, landed = self.from_line(x0, xf, horizon, m)
            if not landed:
                continue
            for scale in (1.0, 0.8, 0.6):
                _, ut, t, ok = self.landing(m, "time").solve(
                    x0, xf, horizon * scale, still, x, np.clip(u, -self.bound, self.bound))
                if ok and np.abs(ut).max() <= self.bound * (1 + 1e-6):
                    found.append((t, ut))
        for t, ut in sorted(found, key=lambda pair: pair[0]):    # the least that verifies
            miss = _miss(_reintegrated(self.params, x0, ut, t, (), 0.0), xf)
            if miss <= VERIFIED:
                return t, miss
        return None, None

    def _smooth_random(self, modes: int = 4) -> np.ndarray:
        t = np.linspace(0.0, 1.0, self.n)
        u = sum(self.rng.normal() / k * np.sin(k * math.pi * t + self.rng.uniform(0, 2 * math.pi))
                for k in range(1, modes + 1))
        return self.bound * self.rng.uniform(0.3, 1.0) * u / max(np.abs(u).max(), 1e-9)


def parse_profiles(text: str) -> list[int]:
    """Profile numbers from "0-49,60": numbers and ranges (ValueError otherwise)."""
    out = []
    for part in text.split(","):
        low, _, high = part.partition("-")
        out += list(range(int(low), int(high or low) + 1))
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", choices=("speeds", "after-elbow", "semi-causal",
                                          "non-causal", "solve-time"))
    parser.add_argument("--case", default="sim1_pp")
    parser.add_argument("--speeds", default=None,
                        help="elbow speeds (rad/s); default 0.1,0.3,0.6,1.2,2.0,3.0 for "
                        "speeds, 0.6,1.2 for solve-time")
    parser.add_argument("--profiles", default="0-49")
    parser.add_argument("--random", type=int, default=2, help="random starts per problem")
    args = parser.parse_args(argv)
    try:
        import casadi  # noqa: F401
    except ImportError:
        print("study_pulse_oracle: needs casadi: pip install -e \".[oracle]\"",
              file=sys.stderr)
        return 2

    from ptlum.errors import UsageError
    from ptlum.experiments.paper import paper_case
    from ptlum.experiments.robustness import DURATION
    from ptlum.plant.imperfect import random_pulses

    try:
        profiles = parse_profiles(args.profiles)
    except ValueError:
        parser.error(f"--profiles: expected numbers and ranges such as 0-49,60, got "
                     f"{args.profiles!r}")
    try:
        paper = paper_case(args.case)
    except UsageError as exc:
        print(f"study_pulse_oracle: {exc}", file=sys.stderr)
        return 2
    config, bound = paper.config, paper.tau_bound
    if config.system.passive != 1:
        print(f"study_pulse_oracle: {args.case} is not a Pendubot case (the Acrobot's bound "
              "is exact: study_pulse_feasibility.py)", file=sys.stderr)
        return 2
    xf = np.array([*config.qd, 0.0, 0.0])
    d = _elbow_inertia(config.params)
    speeds = args.speeds or ("0.6,1.2" if args.study == "solve-time" else
                             "0.1,0.3,0.6,1.2,2.0,3.0")
    try:
        speeds = [float(v) for v in speeds.split(",")]
    except ValueError:
        parser.error(f"--speeds: expected numbers such as 0.6,1.2, got {args.speeds!r}")
    started = time.perf_counter()
    if args.study == "solve-time":
        _solve_times(config.params, bound, xf, speeds, args.case)
        return 0
    if args.study == "speeds":
        oracle = Oracle(config.params, bound, 100, 0.01, args.random, 0)
        print(f"\n{args.case}: the least time to land from the target at rest with the elbow "
              f"at dq2, |tau_a| <= {bound:g} N m\n")
        print("| dq2 (rad/s) | least time (s) | re-integration miss |\n|---|---|---|")
        for v in speeds:
            t, miss = oracle.least_time(xf + [0.0, 0.0, 0.0, v], xf, (1.5, 2.0, 3.0))
            print(f"| {v:g} | {'not found' if t is None else f'{t:.3f}'} | "
                  f"{'' if miss is None else f'{miss:.1e}'} |", flush=True)
        print(f"\n{time.perf_counter() - started:.0f} s")
        return 0
    n, substep = (160, 0.005) if args.study == "non-causal" else (100, 0.005)
    oracle = Oracle(config.params, bound, n, substep, args.random, 1)
    print(f"\n{args.case}, {args.study}: the least peak |tau_a| found to land (tau_max "
          f"{bound:g} N m)\n")
    print("| profile | dq2 jump (rad/s) | from (s) | peak (N m) | within tau_max | miss |\n"
          "|---|---|---|---|---|---|")
    feasible = total = 0
    unpushed = ()
    if args.study == "non-causal":
        unpushed = (oracle.unpushed(np.array([*config.q0, 0.0, 0.0]), xf, DURATION),)
    for profile in profiles:
        pulses = random_pulses(profile, bound, 7.0)
        last = max((p for p in pulses if p.joint == 2), key=lambda p: p.center)
        jump = last.impulse() / d
        if args.study == "after-elbow":
            t0 = last.center + 2 * last.sigma
            x0, known = xf + [0.0, 0.0, 0.0, jump], ()
        elif args.study == "semi-causal":
            t0 = max(0.0, last.center - 2 * last.sigma)
            x0, known = xf.copy(), [p for p in pulses if p.center + 3 * p.sigma > t0]
        else:
            t0, x0, known = 0.0, np.array([*config.q0, 0.0, 0.0]), pulses
        peak, miss = oracle.least_peak(x0, xf, DURATION - t0, known, t0,
                                       first_within=args.study == "non-causal",
                                       starts=unpushed)
        ok = peak is not None and peak <= bound * (1 + 1e-6)
        feasible, total = feasible + ok, total + 1
        print(f"| {profile} | {jump:.2f} | {t0:.2f} | "
              f"{'not found' if peak is None else f'{peak:.3f}'} | {'yes' if ok else 'no'} | "
              f"{'' if miss is None else f'{miss:.1e}'} |", flush=True)
    print(f"\n{args.case}, {args.study}: {feasible} of {total} profiles land within "
          f"{bound:g} N m ({time.perf_counter() - started:.0f} s)")
    return 0


def _solve_times(params, bound: float, xf, speeds, case: str) -> None:
    """The ``solve-time`` study's table (module docstring)."""
    print(f"\n{case}: one solve of the least-peak landing from a straight line, then a "
          f"re-solve from its solution (tau_max {bound:g} N m, not imposed)\n")
    print("| intervals | dq2 (rad/s) | T (s) | first solve | lands | peak (N m) | re-solve | "
          "lands | peak (N m) |\n|---|---|---|---|---|---|---|---|---|")
    moved = np.array([0.0, 0.01, 0.0, 0.02])
    for n, max_substep in ((24, 0.02), (40, 0.0125)):
        oracle = Oracle(params, bound, n, max_substep, 0, 0)
        for v in speeds:
            x0 = xf + [0.0, 0.0, 0.0, v]
            for horizon in (1.5, 2.0):
                m = oracle.substeps(horizon)
                started = time.perf_counter()
                x, u, _, landed = oracle.from_line(x0, xf, horizon, m)
                first = time.perf_counter() - started
                started = time.perf_counter()
                _, u2, _, landed2 = oracle.landing(m).solve(x0 + moved, xf, horizon - 0.1,
                                                            _no_pulses(n, m), x, u)
                again = time.perf_counter() - started
                print(f"| {n} | {v:g} | {horizon:g} | {first * 1e3:.0f} ms | "
                      f"{'yes' if landed else 'no'} | {np.abs(u).max():.2f} | "
                      f"{again * 1e3:.0f} ms | {'yes' if landed2 else 'no'} | "
                      f"{np.abs(u2).max():.2f} |", flush=True)


def _elbow_inertia(params) -> float:
    from ptlum.plant.dynamics import inertia_coefficients

    return inertia_coefficients(params)[2]


if __name__ == "__main__":
    sys.exit(main())
