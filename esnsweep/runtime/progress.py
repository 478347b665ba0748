"""What a long job shows and how it stops: a one-line progress bar with networks/s and ETA,
and Ctrl-C asking to stop after the current chunk."""

from __future__ import annotations

import contextlib
import signal
import sys
import time


class Progress:
    """A one-line progress bar on stderr with networks/s and ETA.

    The rate is measured from the first update on: before it, the programs compile, and
    counting that time would make the first ETA many times too long."""

    def __init__(self, total: int, done: int, enabled: bool, label: str):
        self.total, self.done, self.enabled, self.label = total, done, enabled, label
        self.start_done = done
        self.first: tuple[float, int] | None = None
        self.last = 0.0
        self.open_line = False

    def message(self, text: str) -> None:
        if self.enabled:
            print(f"\r[{self.label}] {text}".ljust(79), file=sys.stderr, flush=True)
            self.open_line = False

    def __call__(self, n: int) -> None:
        self.done += n
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, self.done)
        if not self.enabled or (now - self.last < 0.5 and self.done < self.total):
            return
        self.last = now
        t0, d0 = self.first
        rate = (self.done - d0) / (now - t0) if now > t0 and self.done > d0 else 0.0
        eta = f"{(self.total - self.done) / rate:,.0f}s" if rate > 0 else "--"
        shown = f"{rate:,.0f} net/s" if rate > 0 else "-- net/s"
        end = "" if self.done < self.total else "\n"
        print(f"\r[{self.label}] {self.done:,}/{self.total:,} networks  {shown}  "
              f"ETA {eta}".ljust(79), end=end, file=sys.stderr, flush=True)
        self.open_line = not end

    def close(self) -> None:
        """End a bar left mid-line (an interrupted run), so the next message starts anew."""
        if self.enabled and self.open_line:
            print(file=sys.stderr, flush=True)
            self.open_line = False



class StopAfterChunk:
    """SIGINT handler: the first Ctrl-C asks to stop after the current chunk."""

    def __init__(self):
        self.requested = False
        self._old = None

    def __enter__(self):
        def handler(signum, frame):
            if self.requested:
                raise KeyboardInterrupt
            self.requested = True
            print("\nesnsweep: stopping after the current chunk (Ctrl-C again to abort)",
                  file=sys.stderr, flush=True)

        with contextlib.suppress(ValueError):  # not in the main thread
            self._old = signal.signal(signal.SIGINT, handler)
        return self

    def __exit__(self, *exc):
        if self._old is not None:
            signal.signal(signal.SIGINT, self._old)
