"""The identifier's compiled fits (_start_fit, _windowed_fit, _delay_fit) against the
Python they replaced, bit for bit: every field of both fits, of the estimate and of the
delay residuals, on memories taken along motions that reach each of the fit's branches
(nominal, all seven, the active joint's pair, (a, b, d) alone, the passive identity's
ratios, the windowed fit)."""

import math
import struct

import numpy as np
import pytest
from test_identification import _identify

from ptlum.plant.identification import (
    _INERTIA,
    _NO_BLOCK,
    _NO_COLUMNS,
    _PAIR_COLUMNS,
    _lag_residuals,
    _solved_fit,
    _window_block,
    velocity_noise_normal,
    velocity_noise_rows,
)


def _written_noise_normal(var1, var2, samples, c_sum, c2_sum):
    # velocity_noise_normal as first written in Python (before the compiled _noise_share
    # became its one source): the reference for its rounding, entry by entry.
    return np.array([
        [var1 * samples, 2.0 * var1 * c_sum, 0.0],
        [2.0 * var1 * c_sum, (5.0 * var1 + var2) * c2_sum, (var1 + var2) * c_sum],
        [0.0, (var1 + var2) * c_sum, (var1 + 2.0 * var2) * samples]])


def _written_noise_rows(var1, var2, samples, c_sum, c2_sum):
    # velocity_noise_rows as first written, likewise.
    first = np.array([[var1 * samples, 2.0 * var1 * c_sum, 0.0],
                      [2.0 * var1 * c_sum, (4.0 * var1 + var2) * c2_sum, var2 * c_sum],
                      [0.0, var2 * c_sum, var2 * samples]])
    second = np.array([[0.0, 0.0, 0.0],
                       [0.0, var1 * c2_sum, var1 * c_sum],
                       [0.0, var1 * c_sum, (var1 + var2) * samples]])
    return first, second


class _PythonFits:
    """MomentumIdentifier's fits as numpy glue around the compiled _solved_fit and
    _lag_residuals, as they were written before the glue was compiled (commit e336051)."""

    def __init__(self, identifier):
        self.id = identifier
        n, passive = identifier.n, identifier.passive
        self.pair_fit = None
        subsets = {_INERTIA, tuple(range(n))}
        if identifier.friction and passive is not None:
            cols = _INERTIA + _PAIR_COLUMNS[1 - passive]
            self.pair_fit = (cols, list(cols), np.ix_(cols, cols))
            subsets.add(cols)
        self.scales = {}
        for cols in subsets:
            scale = identifier._scale[list(cols)]
            self.scales[cols] = (scale, np.outer(scale, scale))
        self.passive_columns = {}
        if passive is not None:
            own = (1, 2, 4, 6) if passive == 1 else (0, 1, 2, 3, 5)
            for cols in subsets:
                positions = [i for i, column in enumerate(cols) if column in own]
                inertia = [k for k, i in enumerate(positions) if cols[i] < 3]
                others = [i for i, column in enumerate(cols) if column not in own]
                self.passive_columns[cols] = tuple(
                    np.array(indices, dtype=np.int64) for indices in (positions, inertia,
                                                                      others))

    def velocity_noise(self, state):
        count = int(state[self.id._slices["samples"]][0])
        if count < 3:
            return np.zeros(2)
        from ptlum.plant.observer import SECOND_DIFFERENCE_VARIANCE
        return state[self.id._slices["second"]] / (SECOND_DIFFERENCE_VARIANCE * (count - 2))

    def start_noise(self, state, var1, var2):
        if not self.id.bias_compensated:
            return None
        at = self.id._slices
        c_sum, c2_sum = state[at["cos_sums"]]
        return _written_noise_normal(var1, var2, int(state[at["samples"]][0]), c_sum,
                                     c2_sum) * self.scales[_INERTIA][1]

    def right_hand_side(self, state, lag):
        at, n = self.id._slices, self.id.n
        if lag == 0:
            return state[at["moment"]], float(state[at["square"]][0])
        moments = state[at["lag_moment"]]
        return moments[(lag - 1) * n: lag * n], float(state[at["lag_square"]][lag - 1])

    def fits_of(self, state, lag=0):
        ident = self.id
        n, at = ident.n, ident._slices
        moment, square = self.right_hand_side(state, lag)
        samples = int(state[at["samples"]][0])
        var1, var2 = self.velocity_noise(state)
        c_sum, c2_sum = state[at["cos_sums"]]
        outer = self.scales[_INERTIA][1]
        noise = self.start_noise(state, var1, var2)
        alone = None
        if ident.passive is not None:
            share = np.zeros((3, 3))
            if ident.bias_compensated:
                share = velocity_noise_rows(var1, var2, samples, c_sum, c2_sum)[
                    ident.passive] * outer
            alone = (state[at["passive_normal"]].reshape(n, n), share)
        start = self.estimate_from(state[at["normal"]].reshape(n, n), moment, square,
                                   int(state[at["rows"]][0]), noise, samples, alone)
        if ident.window <= 0:
            return start, None
        normal, moment, square, rows, shares = _window_block(state, ident._starts, n)
        normal = normal + state[at["fe_normal"]].reshape(n, n)
        moment = moment + state[at["fe_moment"]]
        square += float(state[at["fe_square"]][0])
        rows += float(state[at["fe_rows"]][0])
        noise = None
        if ident.bias_compensated:
            total = shares + state[at["fe_noise"]]
            noise = _written_noise_normal(var1, var2, *total) * outer
        return start, self.estimate_from(normal, moment, square, int(rows), noise, samples)

    def estimate_from(self, normal, moment, square, rows, noise3, samples, alone=None):
        ident = self.id
        n = ident.n
        noise = np.zeros((n, n))
        if noise3 is not None:
            noise[:3, :3] = noise3
        if alone is not None:
            alone_noise = np.zeros((n, n))
            alone_noise[:3, :3] = alone[1]
            alone = (alone[0], alone_noise)
        nominal = np.concatenate([ident._theta0, np.zeros(n - 3)])
        values, covariance, relative, condition, identified = self.fit(
            normal, moment, square, rows, noise, alone)
        if identified and n > 3:
            return ident._result(values, covariance, relative, condition, True, True,
                                 samples)
        if self.pair_fit is not None:
            cols, listed, index = self.pair_fit
            fit, block, spread, _, determined = self.fit(
                normal[index], moment[listed], square, rows, noise[index],
                None if alone is None else (alone[0][index], alone[1][index]), cols)
            if determined:
                values = np.zeros(n)
                values[listed] = fit
                covariance, errors = np.full((n, n), np.inf), np.full(n, np.inf)
                covariance[index] = block
                errors[listed] = spread
                return ident._result(values, covariance, errors, condition, True, True,
                                     samples)
        if n > 3:
            theta, block, spread, _, determined = self.fit(
                normal[:3, :3], moment[:3], square, rows, noise[:3, :3],
                None if alone is None else (alone[0][:3, :3], alone[1][:3, :3]))
            if determined:
                covariance = np.full((n, n), np.inf)
                covariance[:3, :3] = block
                return ident._result(np.concatenate([theta, np.zeros(n - 3)]), covariance,
                                     np.concatenate([spread, relative[3:]]), condition,
                                     True, False, samples)
        return ident._result(values if identified else nominal, covariance, relative,
                             condition, identified, False, samples)

    def fit(self, normal, moment, square, rows, noise, alone=None, columns=None):
        columns = tuple(range(moment.size)) if columns is None else columns
        scale, outer = self.scales[columns]
        if alone is None:
            own, own_noise = _NO_BLOCK, _NO_BLOCK
            positions, inertia, others = _NO_COLUMNS, _NO_COLUMNS, _NO_COLUMNS
        else:
            own, own_noise = (np.ascontiguousarray(block) for block in alone)
            positions, inertia, others = self.passive_columns[columns]
        values, covariance, relative, condition, identified = _solved_fit(
            np.ascontiguousarray(normal), np.ascontiguousarray(noise),
            np.ascontiguousarray(moment), float(square), int(rows), self.id.max_condition,
            self.id.max_relative_error, alone is not None, own, own_noise, positions,
            inertia, others)
        return values * scale, covariance * outer, relative, condition, identified

    def delay_residuals(self, state):
        ident = self.id
        at, n = ident._slices, ident.n
        normal = state[at["normal"]].reshape(n, n)
        noise = self.start_noise(state, *self.velocity_noise(state))
        corrected = normal
        if noise is not None:
            corrected = normal.copy()
            corrected[:3, :3] -= noise
        moments = np.column_stack([state[at["moment"]],
                                   state[at["lag_moment"]].reshape(ident.lags, n).T]) \
            if ident.lags else state[at["moment"]][:, None]
        squares = np.concatenate([state[at["square"]], state[at["lag_square"]]])
        residuals = _lag_residuals(np.ascontiguousarray(normal), corrected,
                                   np.ascontiguousarray(moments), squares, ident.max_condition)
        if residuals is None:
            return None
        residuals[int(state[at["samples"]][0]) // 4 + 1:] = math.inf
        return residuals


def _bits(estimate):
    """Every field of an Estimate, its floats as their bytes (NaN, -0.0 and all)."""
    return (estimate.theta.tobytes(), None if estimate.friction is None else
            estimate.friction.tobytes(), estimate.covariance.tobytes(),
            estimate.relative_error.tobytes(), struct.pack("d", estimate.condition),
            type(estimate.condition), estimate.identified, estimate.friction_identified,
            estimate.samples, estimate.windowed)


#: Motions whose memories reach every branch between them (counted on the Python path:
#: not identified, all seven, the active pair, (a, b, d) alone, the passive ratios taken,
#: the windowed fit taken).
CASES = {
    "pendubot, friction: its pair, then all seven": dict(
        system="pendubot", friction=True, passive=1, lags=2),
    "acrobot, friction, unseen torque: the windowed fit": dict(
        system="acrobot", friction=True, passive=0, unseen_torque=0.02, window=0.25),
    "acrobot, friction on a frictionless arm, noise: (a, b, d) alone": dict(
        system="acrobot", friction=True, rough=False, passive=0, noise=(1e-3, 1e-2),
        lags=3),
    "acrobot, friction, a late sensor": dict(
        system="acrobot", friction=True, passive=0, delay=2, lags=4),
    "pendubot, plain least squares, unseen torque": dict(
        system="pendubot", passive=1, bias_compensated=False, unseen_torque=0.1,
        window=0.25, lags=2),
    "pendubot, friction, no passive joint given": dict(
        system="pendubot", friction=True, lags=2),
}


@pytest.mark.parametrize("case", list(CASES))
def test_the_compiled_fits_are_the_python_fits_bit_for_bit(case):
    snapshots = []
    identifier = _identify(seconds=2.0, snapshots=snapshots, **CASES[case])
    python = _PythonFits(identifier)
    for state in snapshots:
        for lag in range(identifier.lags + 1):
            start, windowed = identifier.fits_of(state, lag)
            start_py, windowed_py = python.fits_of(state, lag)
            assert _bits(start) == _bits(start_py)
            assert (windowed is None) == (windowed_py is None)
            if windowed is not None:
                assert _bits(windowed) == _bits(windowed_py)
        residuals, residuals_py = (fits.delay_residuals(state) for fits in
                                   (identifier, python))
        assert (residuals is None) == (residuals_py is None)
        if residuals is not None:
            assert residuals.tobytes() == residuals_py.tobytes()


def test_the_compiled_noise_shares_round_as_the_formulas_first_written():
    # The fit from the start takes them with whole samples, the windowed fit with the
    # windows' (1 - 1/K)-weighted counts; the public functions are the unscaled shares.
    from ptlum.plant.identification import _noise_share

    rng = np.random.default_rng(0)
    scale = rng.uniform(0.01, 1.0, 3)
    outer = np.outer(scale, scale)
    for k in range(200):
        samples = int(rng.integers(3, 10 ** 5))
        samples = samples if k % 2 else samples * rng.uniform(0.5, 1.0)
        args = (*rng.uniform(0.0, 1e-3, 2), samples, rng.uniform(-1.0, 1.0) * samples,
                rng.uniform(0.0, 1.0) * samples)
        assert _noise_share(*args, outer, -1).tobytes() == \
            (_written_noise_normal(*args) * outer).tobytes()
        assert velocity_noise_normal(*args).tobytes() == \
            _written_noise_normal(*args).tobytes()
        for joint in (0, 1):
            assert _noise_share(*args, outer, joint).tobytes() == \
                (_written_noise_rows(*args)[joint] * outer).tobytes()
            assert velocity_noise_rows(*args)[joint].tobytes() == \
                _written_noise_rows(*args)[joint].tobytes()
