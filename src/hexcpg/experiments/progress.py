"""The progress bars of the commands, on stderr: a 0-100 % bar (:func:`progress`), one of a
walk's ticks (:class:`TickBar`), and the long commands' (demo, reproduce) :class:`StepBar`, real
progress from the first second.

A long command's work is a list of steps, each with a weight (its share of the time, measured),
and a long step reports fractions of itself (:meth:`StepBar.part`), so the bar moves from
the first second instead of sitting at ``0/N [?]`` until the first step ends.
"""

from __future__ import annotations

import sys
from collections.abc import Callable


def progress(desc: str, enabled: bool) -> Callable[[float, float], None]:
    """A 0-100 % bar on stderr, drawn at the first update (so input refused first draws none)."""
    from tqdm import tqdm

    bars: list[tqdm] = []

    def update(done: float, total: float) -> None:
        if not enabled:
            return
        if not bars:
            bars.append(tqdm(total=100, desc=desc, unit="%", leave=False, file=sys.stderr))
        bar = bars[0]
        bar.n = int(100 * done / total)
        bar.refresh()
        if done >= total:
            bar.close()

    return update


def close_bars() -> None:
    """Clear every open tqdm bar (tqdm's own registry), so an error starts a clean line."""
    tqdm_mod = sys.modules.get("tqdm")
    if tqdm_mod is not None:
        for bar in list(getattr(tqdm_mod.tqdm, "_instances", ())):
            bar.close()


class TickBar:
    """Observer: a progress bar of the walk's ticks, drawn on stderr from the first tick."""

    def __init__(self, desc: str, ticks: int) -> None:
        self.update = progress(desc, True)
        self.ticks = ticks

    def on_tick(self, k: int, obs: object, action: object) -> None:
        if k % 50 == 0 or k + 1 == self.ticks:
            self.update(k + 1, self.ticks)

    def close(self) -> None:
        self.update(self.ticks, self.ticks)  # closes (and clears) the bar


class StepBar:
    """A tqdm bar in % of the estimated work: a weight a step, and fractions inside a step."""

    def __init__(self, weights: list[float], enabled: bool, desc: str) -> None:
        from tqdm import tqdm

        fmt = "{desc}: {percentage:3.0f}%|{bar}| [{elapsed}<{remaining}]"
        self.weights, self.desc = weights, desc
        self.bar = tqdm(total=sum(weights), desc=desc, disable=not enabled, bar_format=fmt)
        self.step, self.done = 0, 0.0

    def start(self, what: str) -> None:
        self.bar.set_description_str(f"{self.desc}: {what}")
        self.bar.refresh()

    def part(self, start: float, width: float) -> Callable[[float, float], None]:
        """A callback ``(done, total)`` that fills ``[start, start + width]`` of the current step."""

        def update(done: float, total: float) -> None:
            w = self.weights[self.step]
            self.bar.n = self.done + w * (start + width * min(1.0, done / max(total, 1)))
            self.bar.refresh()

        return update

    def finish_step(self) -> None:
        self.done += self.weights[self.step]
        self.step += 1
        self.bar.n = self.done
        self.bar.refresh()

    def close(self) -> None:
        self.bar.close()


__all__ = ["StepBar", "TickBar", "close_bars", "progress"]
