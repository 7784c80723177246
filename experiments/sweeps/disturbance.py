"""Band-limited torque noise on the plant's active joint, for robustness sweeps.

A sweep's ``[disturbance]`` table::

    [disturbance]
    torque = { std = 0.02, bandwidth_hz = 20 }   # N m, Hz

adds to the plant's active joint a Gaussian noise torque whose spectrum is flat up to
``bandwidth_hz`` and zero above it, with standard deviation ``std`` over the run. The
noise is sampled on the communication grid and held over each step (the plant's
``tau_dist`` input: ``tau1_dist``/``tau2_dist`` of the FMU), so the native plant and
the FMU see the same torque. The controller does not know about it.

A realisation is a pure function of its random generator, so a sweep that seeds the
generator from (seed, sample index) reproduces every sample's noise bit for bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ptlum.plant import System

__all__ = ["TorqueNoise", "band_limited_noise", "disturbance_torque"]


@dataclass(frozen=True)
class TorqueNoise:
    """Band-limited Gaussian noise torque on the active joint.

    Attributes
    ----------
    std : float
        Standard deviation of the realised noise over the run (N m).
    bandwidth_hz : float
        Highest frequency present (Hz); at most the Nyquist frequency of the
        communication step, ``1 / (2 step)``.
    """

    std: float
    bandwidth_hz: float


def band_limited_noise(rng: np.random.Generator, n: int, step: float, std: float,
                       bandwidth_hz: float) -> np.ndarray:
    """Gaussian noise sampled every ``step`` s, band-limited to ``bandwidth_hz``.

    White Gaussian noise has its Fourier coefficients above the bandwidth set to
    zero (an ideal low-pass, so no energy leaks above it) and is then scaled so
    that the realisation's standard deviation is exactly ``std``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The only source of randomness: the same generator state gives the same noise.
    n : int
        Number of samples.
    step : float
        Sampling interval (s).
    std : float
        Standard deviation of the result (any value; ``inf`` gives an infinite torque,
        which a plant refuses: useful to provoke a failure).
    bandwidth_hz : float
        Cut-off frequency (Hz), > 0.

    Returns
    -------
    ndarray, shape (n,)

    Examples
    --------
    >>> import numpy as np
    >>> noise = band_limited_noise(np.random.default_rng(0), 5001, 1e-3, 0.02, 20.0)
    >>> round(float(noise.std()), 12)
    0.02
    >>> spectrum = np.abs(np.fft.rfft(noise))
    >>> bool(spectrum[np.fft.rfftfreq(5001, 1e-3) > 20.0].max() < 1e-12)
    True
    """
    white = rng.standard_normal(n)
    if std == 0.0 or n < 2:
        return np.zeros(n)
    spectrum = np.fft.rfft(white)
    spectrum[np.fft.rfftfreq(n, step) > bandwidth_hz] = 0.0
    filtered = np.fft.irfft(spectrum, n)
    spread = filtered.std()
    if spread == 0.0:       # only the DC bin survived: a constant carries no variance
        return np.zeros(n)
    return filtered * (std / spread)


def disturbance_torque(noise: TorqueNoise | None, system: System, n: int, step: float,
                       rng: np.random.Generator) -> np.ndarray | None:
    """The (n, 2) external torque of one run: the noise on the active joint, zero elsewhere.

    Parameters
    ----------
    noise : TorqueNoise or None
        None gives None (no disturbance input at all).
    system : System
        Decides which joint is active.
    n : int
        Number of communication points.
    step : float
        Communication step (s).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n, 2), or None

    Examples
    --------
    >>> import numpy as np
    >>> from ptlum.plant import System
    >>> torque = disturbance_torque(TorqueNoise(0.1, 50.0), System.PENDUBOT, 1001, 1e-3,
    ...                             np.random.default_rng(1))
    >>> torque.shape, bool(np.all(torque[:, 1] == 0.0))
    ((1001, 2), True)
    """
    if noise is None:
        return None
    torque = np.zeros((n, 2))
    torque[:, system.active] = band_limited_noise(rng, n, step, noise.std, noise.bandwidth_hz)
    return torque
