"""Sending the newest plan again until every ``/fleet/plan`` reader acknowledged it.

A reliable sample lost on a lossy link waits for the writer's next DDS heartbeat before
it is sent again. A new sample of the same plan goes out at once, and with history depth
1 it replaces the lost one in every reader that missed it; the followers ignore a plan
they already hold (same stamp, same content). The worker asks whether every reader
acknowledged (no wait) every ``plan_repeat_period_s`` and stops as soon as they all did,
so on a sound link nothing is repeated; it gives up after ``plan_repeat_for_s``; a newer
plan replaces the one being repeated.
"""
from __future__ import annotations

import enum


class Repeat:
    """One plan message being repeated.

    Attributes: ``msg`` (the message, sent unchanged), ``stamp_ns`` (its epoch),
    ``period_s``, ``published`` / ``until`` / ``due`` (monotonic s: first sent, give up,
    next step), ``count`` (re-publications so far).
    """

    def __init__(self, msg, stamp_ns: int, period_s: float, for_s: float, now_s: float):
        self.msg = msg
        self.stamp_ns = stamp_ns
        self.period_s = period_s
        self.published = now_s
        self.until = now_s + for_s
        self.due = now_s + period_s
        self.count = 0


class Step(enum.Enum):
    """One period's outcome: every reader acknowledged, time is up, or send it again."""

    ACKNOWLEDGED = "acknowledged"
    EXPIRED = "expired"
    AGAIN = "again"


class PlanRepeats:
    """The repeat in progress (``current``, or None) and ``count_of_newest``, how many
    times the newest plan has been sent again (heartbeat key ``plan_repeats``)."""

    def __init__(self):
        self.current: Repeat | None = None
        self.count_of_newest = 0

    def start(self, msg, stamp_ns: int, period_s: float, for_s: float, now_s: float) -> None:
        """``msg`` was just published: repeat it (period 0: never)."""
        self.count_of_newest = 0
        self.current = Repeat(msg, stamp_ns, period_s, for_s, now_s) if period_s > 0.0 else None

    def due_in(self, now_s: float) -> float | None:
        """Seconds until the next step (<= 0: due now), None when nothing is repeated."""
        return None if self.current is None else self.current.due - now_s

    def step(self, repeat: Repeat, now_s: float, all_acknowledged: bool) -> Step:
        """Decide one period of ``repeat``; it stops being current unless AGAIN."""
        if all_acknowledged:
            outcome = Step.ACKNOWLEDGED
        elif now_s >= repeat.until:
            outcome = Step.EXPIRED
        else:
            return Step.AGAIN
        self.stop(repeat)
        return outcome

    def sent(self, repeat: Repeat, now_s: float) -> None:
        """``repeat`` was sent once more at ``now_s``."""
        repeat.count += 1
        repeat.due = now_s + repeat.period_s
        if self.current is repeat:
            self.count_of_newest = repeat.count

    def stop(self, repeat: Repeat) -> None:
        if self.current is repeat:
            self.current = None


def expired_text(repeat: Repeat, now_s: float) -> str:
    """The warning when ``repeat`` is given up at ``now_s``."""
    return (f"plan with epoch {repeat.stamp_ns * 1e-9:.3f} s still not acknowledged by every reader "
            f"{now_s - repeat.published:.1f} s after it was published ({repeat.count} re-publications): "
            "left to DDS's own retransmission")
