"""Points that fill a box of parameters: grids and space-filling samples with fixed seeds.

A study that varies ``d`` parameters asks for points of the unit cube ``[0, 1)^d`` and
maps each coordinate onto its parameter's range itself (linearly for a sweep, linearly
or logarithmically for the starts of an optimization):

- :func:`unit_samples`: a Latin hypercube (``"lhs"``) or the first points of a scrambled
  Sobol sequence (``"sobol"``), from ``scipy.stats.qmc``. The same ``seed`` gives the
  same points, bit for bit, on every machine and with every scipy from 1.11 on;
- :func:`full_factorial`: every combination of given values per parameter (a grid).

The generator is seeded with ``numpy.random.default_rng(seed)`` in every scipy version:
scipy 1.15 renamed the engines' ``seed`` argument to ``rng``, and from 1.15 on a plain
integer passed as ``seed`` is no longer the same stream as ``rng=default_rng(seed)``.
Passing the Generator keeps the numbers of older sweeps and optimizations.
"""

from __future__ import annotations

import itertools
import warnings
from collections.abc import Sequence

import numpy as np

from backsim.errors import BacksimError

__all__ = ["SAMPLE_METHODS", "SamplingError", "full_factorial", "unit_samples"]

#: The space-filling samples :func:`unit_samples` draws.
SAMPLE_METHODS = ("lhs", "sobol")


class SamplingError(BacksimError, ValueError):
    """A sample method that is not one of :data:`SAMPLE_METHODS`."""


def unit_samples(n: int, d: int, seed: int, method: str = "lhs") -> np.ndarray:
    """``n`` points of the unit cube in ``d`` dimensions, one row per point.

    Parameters
    ----------
    n
        The number of points.
    d
        The number of dimensions (parameters).
    seed
        The seed of the scrambling; the same seed gives the same points.
    method
        ``"lhs"``: a Latin hypercube (each of ``n`` equal bins of each axis holds one
        point); ``"sobol"``: the first ``n`` points of a scrambled Sobol sequence (its
        balance is best for powers of 2; scipy's warning about other ``n`` is not
        shown: a sweep asks for the samples it wants).

    Returns
    -------
    numpy.ndarray
        Shape ``(n, d)``, values in ``[0, 1)``.

    Raises
    ------
    SamplingError
        ``method`` is not one of :data:`SAMPLE_METHODS` (a ``ValueError``).
    """
    from scipy.stats import qmc  # imported here: scipy.stats takes a second to import

    engines = {"lhs": qmc.LatinHypercube, "sobol": qmc.Sobol}
    if method not in engines:
        raise SamplingError(f"no sample method {method!r}; one of {', '.join(SAMPLE_METHODS)}")
    engine_class = engines[method]
    rng = np.random.default_rng(seed)
    try:
        engine = engine_class(d, rng=rng)
    except TypeError:  # scipy < 1.15 names the argument seed
        engine = engine_class(d, seed=rng)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*balance properties.*")
        return np.asarray(engine.random(n), dtype=float)


def full_factorial(axes: Sequence[np.ndarray]) -> np.ndarray:
    """Every combination of the values of ``axes`` (one array of values per parameter),
    one row per combination, the first parameter varying slowest; shape
    ``(prod(len(a) for a in axes), len(axes))``."""
    return np.array(list(itertools.product(*axes)), dtype=float).reshape(-1, len(axes))
