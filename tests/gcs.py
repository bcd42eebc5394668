"""What the tests' pymavlink ground stations on a stepped harness share: waiting, step by step, for a message."""

from __future__ import annotations


class StepsUntil:
    """A ground station whose ``step()`` advances the rig one 5 ms step and appends what it heard to ``seen``."""

    STEP_S = 0.005
    seen: list

    def until(self, pred, max_s: float = 10.0):
        """The first message heard for which ``pred`` holds, stepping at most ``max_s`` of simulated time."""
        for _ in range(int(max_s / self.STEP_S)):
            self.step()
            for m in self.seen:
                if pred(m):
                    return m
            self.seen.clear()
        raise AssertionError(f"condition not met within {max_s:g} s of simulated time")
