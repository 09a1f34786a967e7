"""The progress bar of the long commands (demo, reproduce): real progress from the first second.

A command's work is a list of steps, each with a weight (its share of the time, measured),
and a long step reports fractions of itself (:meth:`StepBar.part`), so the bar moves from
the first second instead of sitting at ``0/N [?]`` until the first step ends.
"""

from __future__ import annotations

from collections.abc import Callable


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


__all__ = ["StepBar"]
