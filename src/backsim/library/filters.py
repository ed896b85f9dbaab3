"""Analog low-pass filter design: CriticalDamping, Bessel and Butterworth of any order.

The meaning follows ``Modelica.Blocks.Continuous.Filter`` with ``filterType = LowPass``
(analog filter types CriticalDamping, Bessel, Butterworth). A design is a cascade of
sections, each with DC gain 1, followed (in fact preceded, it is linear) by an overall
``gain``; ``w_cut = 2*pi*f_cut`` [rad/s]:

* first-order section, pole ``-w`` [rad/s]::

      y' = w*(u - y)                      H(s) = w / (s + w)

* second-order section (complex pole pair, ``a0 = w0^2``, ``a1 = 2*zeta*w0``)::

      y'' + a1*y' + a0*y = a0*u           H(s) = a0 / (s^2 + a1*s + a0)

The filter transfer function is ``H(s) = gain * prod(H_i(s))``.

Characteristics (``p = s / w_cut``):

CriticalDamping
    ``n`` identical real poles, ``H(p) = 1 / (p/alpha + 1)^n``. ``normalized=False``:
    ``alpha = 1`` (each section has ``w = w_cut``, the amplitude at ``f_cut`` is
    ``2^(-n/2)``). ``normalized=True``: ``alpha = sqrt(g^(-2/n) - 1)`` so that
    ``|H(j*w_cut)| = g``, with ``g`` = :data:`HALF_POWER` by default, which gives Modelica's
    documented ``alpha = sqrt(2^(1/n) - 1)`` (``Modelica.Blocks.Continuous.CriticalDamping``).
Butterworth
    Poles on the circle of radius ``w_cut``, ``p_k = w_cut*exp(j*pi*(1/2 + (2k-1)/(2n)))``;
    ``|H(j*w)|^2 = 1 / (1 + (w/w_cut)^(2n))``, so the amplitude at ``f_cut`` is exactly
    ``1/sqrt(2)`` whether normalized or not (Modelica does not rescale it either).
Bessel
    Poles of the reverse Bessel polynomial ``theta_n(s) = sum_k (2n-k)! / (2^(n-k) k! (n-k)!)
    s^k`` (``theta_2 = s^2 + 3s + 3``, ``theta_3 = s^3 + 6s^2 + 15s + 15``, ...).
    ``normalized=False``: ``H(p) = theta_n(0) / theta_n(p)``, the *delay-normalized* Bessel
    filter whose group delay at DC is ``1/w_cut`` seconds. This is Modelica's unnormalized
    convention: ``Modelica.Blocks.Continuous.Internal.Filter.base.Bessel(normalized=false)``
    takes the -3 dB table of ``Internal.Filter.Utilities.BesselBaseCoefficients`` and
    substitutes ``p -> alpha*p`` with the tabulated ``alpha``; the result is
    ``theta_n(p)/theta_n(0)`` (checked to ~1e-15 in the tests, e.g. order 2: table
    ``0.6159132201783791*alpha^2 = 1/3``, ``1.359315879600889*alpha = 1`` with
    ``alpha = 0.7356641785819585``). ``normalized=True``: frequency-scaled so that
    ``|H(j*w_cut)| = g``.

Note on "-3 dB": the base functions used by Modelica's ``Filter`` block normalize
CriticalDamping and Bessel to an amplitude of ``10^(-3/20) = 0.70795`` (exactly -3.000 dB;
``base.CriticalDamping`` uses ``alpha = sqrt(10^(3/(10n)) - 1)``, and the Bessel table is
computed for that level), while the stand-alone ``Modelica.Blocks.Continuous.CriticalDamping``
block and the documentation use ``1/sqrt(2) = 0.70711`` (-3.0103 dB, half power). The two
differ by 0.12 % in amplitude, about 0.1-0.3 % in the cut-off frequency. This module uses half
power by default (``cutoff_gain=HALF_POWER``); pass ``cutoff_gain=MSL_FILTER_3DB`` to
reproduce the coefficients of Modelica's ``Filter`` block to round-off.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from backsim.model.arguments import check_integer, check_real
from backsim.model.errors import ModelError

__all__ = [
    "HALF_POWER",
    "KINDS",
    "MSL_FILTER_3DB",
    "FilterKind",
    "FirstOrderSection",
    "LowPassDesign",
    "SecondOrderSection",
    "Section",
    "bessel_polynomial",
    "canonical_kind",
    "design_lowpass",
    "prototype_poles",
]

FilterKind = Literal["CriticalDamping", "Bessel", "Butterworth"]

#: The supported analog filter characteristics.
KINDS: tuple[str, ...] = ("CriticalDamping", "Bessel", "Butterworth")

#: Amplitude 1/sqrt(2) (-3.0103 dB, half power): the default normalization level.
HALF_POWER: float = 1.0 / math.sqrt(2.0)

#: Amplitude 10^(-3/20) (-3.000 dB) used by the base functions of Modelica's Filter block.
MSL_FILTER_3DB: float = 10.0 ** (-3.0 / 20.0)


@dataclass(frozen=True)
class FirstOrderSection:
    """First-order low-pass section ``y' = w*(u - y)``, ``H(s) = w/(s + w)``.

    ``w`` [rad/s] is the magnitude of the real pole ``-w``; DC gain 1.
    """

    w: float

    @property
    def order(self) -> int:
        return 1

    def denominator(self) -> np.ndarray:
        """Monic denominator ``[1, w]`` (highest power first)."""
        return np.array([1.0, self.w])

    def poles(self) -> np.ndarray:
        return np.array([-self.w + 0j])

    def response(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` at complex ``s`` [rad/s]."""
        return self.w / (np.asarray(s) + self.w)


@dataclass(frozen=True)
class SecondOrderSection:
    """Second-order low-pass section ``y'' + a1*y' + a0*y = a0*u``.

    ``H(s) = a0/(s^2 + a1*s + a0)``; ``a0 = w0^2`` [rad^2/s^2], ``a1 = 2*zeta*w0`` [rad/s];
    DC gain 1.
    """

    a1: float
    a0: float

    @property
    def order(self) -> int:
        return 2

    @property
    def w0(self) -> float:
        """Natural frequency ``sqrt(a0)`` [rad/s] (= modulus of the poles)."""
        return math.sqrt(self.a0)

    @property
    def zeta(self) -> float:
        """Damping ratio ``a1 / (2*sqrt(a0))``."""
        return self.a1 / (2.0 * math.sqrt(self.a0))

    def denominator(self) -> np.ndarray:
        """Monic denominator ``[1, a1, a0]`` (highest power first)."""
        return np.array([1.0, self.a1, self.a0])

    def poles(self) -> np.ndarray:
        return np.roots(self.denominator()).astype(complex)

    def response(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` at complex ``s`` [rad/s]."""
        s = np.asarray(s)
        return self.a0 / (s * s + self.a1 * s + self.a0)


Section = FirstOrderSection | SecondOrderSection


@dataclass(frozen=True)
class LowPassDesign:
    """A low-pass filter realized as a cascade of unit-DC-gain sections times ``gain``.

    ``H(s) = gain * prod(section.response(s))``; the sections are ordered as they are
    cascaded (the real-pole section first, then the pole pairs from best to least damped).
    """

    kind: str
    order: int
    f_cut: float
    normalized: bool
    gain: float
    cutoff_gain: float
    sections: tuple[Section, ...]

    @property
    def w_cut(self) -> float:
        """Cut-off angular frequency ``2*pi*f_cut`` [rad/s]."""
        return 2.0 * math.pi * self.f_cut

    def denominator(self) -> np.ndarray:
        """Monic denominator of ``H(s)``, highest power first (length ``order + 1``)."""
        den = np.array([1.0])
        for sec in self.sections:
            den = np.polymul(den, sec.denominator())
        return den

    def numerator(self) -> float:
        """Constant numerator: ``H(s) = numerator() / polyval(denominator(), s)``."""
        return self.gain * float(self.denominator()[-1])

    def poles(self) -> np.ndarray:
        """All poles [rad/s], section by section."""
        return np.concatenate([sec.poles() for sec in self.sections])

    def response(self, s: np.ndarray) -> np.ndarray:
        """``H(s)`` at complex ``s`` [rad/s], evaluated section by section."""
        h = np.full(np.shape(s), self.gain, dtype=complex)
        for sec in self.sections:
            h = h * sec.response(s)
        return h

    def frequency_response(self, f_hz: np.ndarray) -> np.ndarray:
        """``H(j*2*pi*f)`` at frequencies ``f_hz`` [Hz]."""
        return self.response(2j * math.pi * np.asarray(f_hz, dtype=float))


# -- design ----------------------------------------------------------------------------


def canonical_kind(kind: str) -> str:
    """The canonical spelling of ``kind`` (case-insensitive), or ValueError."""
    if isinstance(kind, str):
        for k in KINDS:
            if kind.lower() == k.lower():
                return k
    raise ModelError(f"kind must be one of {', '.join(map(repr, KINDS))}; got {kind!r}")


def _check_order(order: object) -> int:
    return check_integer("order", order, 1)


def bessel_polynomial(n: int) -> list[int]:
    """Coefficients of the reverse Bessel polynomial ``theta_n``, highest power first.

    ``theta_n(s) = sum_{k=0..n} (2n-k)! / (2^(n-k) * k! * (n-k)!) * s^k`` (exact integers),
    e.g. ``theta_3 = [1, 6, 15, 15]``.
    """
    n = _check_order(n)
    f = math.factorial
    return [f(2 * n - k) // (2 ** (n - k) * f(k) * f(n - k)) for k in range(n, -1, -1)]


def _log_amplitude(poles: np.ndarray, w: float) -> float:
    """``log|H(j*w)|`` of the all-pole unit-DC-gain filter with the given poles."""
    return float(np.sum(np.log(np.abs(poles))) - np.sum(np.log(np.abs(1j * w - poles))))


def _amplitude_crossing(poles: np.ndarray, level: float) -> float:
    """The frequency where ``|H(j*w)| = level`` (amplitude decreasing in w) [rad/s]."""
    from scipy.optimize import brentq

    target = math.log(level)
    lo, hi = 1e-3, 1e3
    while _log_amplitude(poles, lo) < target:
        lo /= 1e3
    while _log_amplitude(poles, hi) > target:
        hi *= 1e3
    return float(
        brentq(lambda w: _log_amplitude(poles, w) - target, lo, hi, xtol=1e-300, rtol=1e-15)
    )


def _bessel_delay_poles(n: int) -> np.ndarray:
    """Poles of ``theta_n(0)/theta_n(s)`` (group delay 1 s at DC)."""
    # Root finding of the (badly scaled) Bessel polynomial for large n is delegated to
    # SciPy's Aberth-Ehrlich implementation; 'delay' is exactly theta_n(0)/theta_n(s).
    from scipy.signal import besselap

    _, p, _ = besselap(n, norm="delay")
    return np.asarray(p, dtype=complex)


def prototype_poles(
    kind: str, order: int, normalized: bool = True, cutoff_gain: float = HALF_POWER
) -> np.ndarray:
    """Poles of the prototype with ``w_cut = 1 rad/s`` (multiply by ``w_cut`` to scale)."""
    kind = canonical_kind(kind)
    n = _check_order(order)
    g = _check_cutoff_gain(cutoff_gain)
    if kind == "CriticalDamping":
        alpha = math.sqrt(g ** (-2.0 / n) - 1.0) if normalized else 1.0
        return np.full(n, -1.0 / alpha, dtype=complex)
    if kind == "Butterworth":
        k = np.arange(1, n + 1)
        return np.exp(1j * math.pi * (0.5 + (2 * k - 1) / (2 * n)))
    p = _bessel_delay_poles(n)
    if normalized:
        p = p / _amplitude_crossing(p, g)
    return p


def _check_cutoff_gain(g: object) -> float:
    v = check_real("cutoff_gain", g)
    if not 0.0 < v < 1.0:
        raise ModelError(f"cutoff_gain must be in (0, 1) (amplitude at f_cut); got {v!r}")
    return v


def _sections_from_poles(poles: np.ndarray, scale: float) -> tuple[Section, ...]:
    """Group poles into unit-DC-gain sections (real ones first), scaled by ``scale``."""
    tol = 1e-9
    real = sorted(float(-p.real) * scale for p in poles if abs(p.imag) <= tol * abs(p))
    upper = [p for p in poles if p.imag > tol * abs(p)]
    pairs = sorted(
        (SecondOrderSection(a1=-2.0 * p.real * scale, a0=(abs(p) * scale) ** 2) for p in upper),
        key=lambda s: -s.zeta,
    )
    if len(real) + 2 * len(pairs) != len(poles):
        raise AssertionError("complex poles of the filter prototype do not come in pairs")
    return tuple(FirstOrderSection(w) for w in real) + tuple(pairs)


def design_lowpass(
    kind: str,
    order: int,
    f_cut: float | str,
    *,
    normalized: bool = True,
    gain: float = 1.0,
    cutoff_gain: float = HALF_POWER,
) -> LowPassDesign:
    """Design a low-pass filter as a cascade of first- and second-order sections.

    Parameters
    ----------
    kind
        ``"CriticalDamping"``, ``"Bessel"`` or ``"Butterworth"`` (case-insensitive).
    order
        Filter order ``n >= 1`` (number of poles).
    f_cut
        Cut-off frequency [Hz], ``> 0``: a number in Hz or a quantity (``"20 Hz"``, a pint
        quantity), converted by :func:`backsim.units.to_unit`.
    normalized
        CriticalDamping/Bessel: scale the frequency so that ``|H(j*2*pi*f_cut)| =
        cutoff_gain * gain``; otherwise the unmodified filter (see the module docstring).
        Butterworth: no effect (its amplitude at ``f_cut`` is ``1/sqrt(2)`` either way).
    gain
        Overall gain (DC gain of the filter), a plain number.
    cutoff_gain
        Amplitude at ``f_cut`` of a normalized filter, in (0, 1); :data:`HALF_POWER`
        (default) or :data:`MSL_FILTER_3DB` (Modelica ``Filter`` block).
    """
    kind = canonical_kind(kind)
    n = _check_order(order)
    fc = check_real("f_cut", f_cut, unit="Hz", block="design_lowpass", positive=True)
    if not isinstance(normalized, (bool, np.bool_)):
        raise ModelError(f"normalized must be True or False; got {normalized!r}")
    k = check_real("gain", gain)
    g = _check_cutoff_gain(cutoff_gain)
    poles = prototype_poles(kind, n, bool(normalized), g)
    sections = _sections_from_poles(poles, 2.0 * math.pi * fc)
    return LowPassDesign(
        kind=kind,
        order=n,
        f_cut=fc,
        normalized=bool(normalized),
        gain=k,
        cutoff_gain=g,
        sections=sections,
    )
