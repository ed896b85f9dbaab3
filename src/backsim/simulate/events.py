"""Events of a run: what a located root means, how the modes flip, and the event record.

The root functions of a state set come in a fixed order (:class:`RootLayout`): the
switching functions of the modes, the determinants of small torn loops, the state
selection watches (these three stop the integration), then the limit margins and the
extremes' derivatives (located and recorded only). A stop is decoded into one
:class:`Stop`; a mode whose switching function crossed zero flips to the side it
crossed to. Every flip is an event ``(t [s], the mode's text)``; a run refuses to go on
when its switches chatter.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from backsim.simulate.errors import SimulationError
from backsim.simulate.functions import TINY, RootLayout

__all__ = ["CHATTER", "EventLog", "Stop", "decode_stop", "modes_after_jump"]

#: Events at (nearly) the same time in a row that mean a switch chatters.
CHATTER = 25


@dataclass(frozen=True, eq=False)
class Stop:
    """What stopped the integration at a located root.

    ``crossed``: per mode, +1/-1 where its switching function crossed upwards or
    downwards, 0 elsewhere; ``modes``: the modes after the crossing (unchanged if no
    switch flips); ``switch``: a mode flips; ``reselect``: a state selection watch
    crossed; ``singular``: a torn loop's determinant changed sign."""

    crossed: np.ndarray
    modes: np.ndarray
    switch: bool
    reselect: bool
    singular: bool


def decode_stop(info: np.ndarray, modes: np.ndarray, layout: RootLayout) -> Stop:
    """Decode the root directions ``info`` (one per root function, :class:`RootLayout`
    order) at a stop, with the present ``modes`` (1.0 on, 0.0 off)."""
    n_modes = len(modes)
    crossed = info[:n_modes]
    new = np.where(crossed > 0, 1.0, np.where(crossed < 0, 0.0, modes))
    return Stop(
        crossed=crossed,
        modes=new,
        switch=not np.array_equal(new, modes),
        reselect=bool(np.any(info[n_modes + layout.singular : layout.stops] != 0)),
        singular=bool(np.any(info[n_modes : n_modes + layout.singular] != 0)),
    )


def modes_after_jump(
    switching: np.ndarray, modes: np.ndarray, keep: np.ndarray | None = None
) -> np.ndarray:
    """The modes that agree with the values of the ``switching`` functions after a jump
    (on where a function is >= 0); ``keep``: modes that must not flip (the switch that
    just happened)."""
    new = np.where(switching + TINY >= 0, 1.0, 0.0)
    if keep is not None:
        new = np.where(keep, modes, new)
    return new


@dataclass
class EventLog:
    """The events of a run: ``(t [s], text of the mode that flipped)`` in order.

    ``max_events``: most events in one run (:class:`SimulationOptions`)."""

    max_events: int
    events: list[tuple[float, str]] = field(default_factory=list)

    def add(self, t: float, flipped: list[str]) -> SimulationError | None:
        """Record the modes ``flipped`` at ``t`` [s]; returns the error that ends the run
        when the switches chatter (too many events, or many at one time), else None."""
        self.events.extend((t, text) for text in flipped)
        if len(self.events) > self.max_events:
            return SimulationError(
                f"more than {self.max_events} events by t = {t:.6g} s: the switches "
                f"chatter ({self.events[-1][1]}); smooth the function or check the model. "
                f"Results up to t = {t:.6g} s are kept.",
                time=t,
            )
        recent = [e for e, _ in self.events[-CHATTER:]]
        if len(recent) == CHATTER and recent[-1] - recent[0] <= 1e-9 * max(1.0, abs(t)):
            return SimulationError(
                f"the switch {self.events[-1][1]} chatters at t = {t:.6g} s: it flips "
                f"{CHATTER} times within 1e-9 s (each side of it makes the other valid). "
                "Smooth the function (a smooth maximum or a regularized root) or check "
                f"the model. Results up to t = {t:.6g} s are kept.",
                time=t,
            )
        return None
