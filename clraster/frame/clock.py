"""Seconds per stage of one frame.

Host stages are timed on the host. Kernels run while the host goes on, and the frame
waits for them at its read-back: a device stage's time is its kernels' execution time
from OpenCL profiling events, and the wait at the end is charged only what is left
after the kernels that ran during it (so stages are not counted twice). A wait before
that (multisampling's list lengths) is timed by `waiting`: no stage's host time, and
the kernels that ran during it are not looked for in the last wait."""

from __future__ import annotations

import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

import pyopencl as cl

PROFILE_START, PROFILE_END = cl.profiling_info.START, cl.profiling_info.END


@dataclass
class StageClock:
    """Seconds per stage of one frame, in run order."""

    seconds: dict[str, float] = field(default_factory=dict)
    _start: float = field(default_factory=time.perf_counter)
    _kernels: list[tuple[str, cl.Event]] = field(default_factory=list)
    _waited: float = 0.0  # in `waiting` so far this frame

    def lap(self, stage: str) -> None:
        """Charge the host time since the last lap to `stage`."""
        now = time.perf_counter()
        self.seconds[stage] = self.seconds.get(stage, 0.0) + now - self._start
        self._start = now

    def kernel(self, stage: str, event: cl.Event) -> None:
        """Charge a kernel's execution time to `stage` once the frame has waited for it."""
        self._kernels.append((stage, event))

    @contextmanager
    def waiting(self) -> Iterator[None]:
        """Around a wait for kernels charged by their events, before the final one: the
        next lap's stage is not charged the wait."""
        start = time.perf_counter()
        try:
            yield
        finally:
            waited = time.perf_counter() - start
            self._start += waited
            self._waited += waited

    def settle(self, waited: str) -> dict[str, float]:
        """After the frame's final wait (lapped as `waited`): add each kernel's time to
        its stage and take those that ran during it out of the wait (all of the other
        stages' kernels but as many as the earlier waits held). Returns the seconds."""
        ran_during_wait = -self._waited
        for stage, event in self._kernels:
            # get_profiling_info: pyopencl's event.profile attributes cost 5 us each
            seconds = 1e-9 * (event.get_profiling_info(PROFILE_END)
                              - event.get_profiling_info(PROFILE_START))
            self.seconds[stage] = self.seconds.get(stage, 0.0) + seconds
            if stage != waited:
                ran_during_wait += seconds
        self.seconds[waited] = max(self.seconds.get(waited, 0.0) - max(ran_during_wait, 0.0),
                                   0.0)
        self._kernels.clear()
        self._waited = 0.0
        return self.seconds
