"""Step progress on the terminal: a rich live display on a TTY, one line per step otherwise,
nothing under --quiet."""

from __future__ import annotations

import sys
import threading


class Progress:
    def __init__(self, enabled: bool = True, console=None):
        self.enabled = enabled
        self._lock = threading.Lock()
        self._tasks: dict[str, int] = {}
        self._live = None
        if enabled and sys.stderr.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn
            from rich.progress import Progress as RichProgress

            self._live = RichProgress(TextColumn("{task.description}"), BarColumn(),
                                      MofNCompleteColumn(), TimeElapsedColumn(),
                                      console=console or Console(stderr=True), transient=False)

    def __enter__(self):
        if self._live is not None:
            self._live.start()
        return self

    def __exit__(self, *exc):
        if self._live is not None:
            self._live.stop()

    def start(self, step: str, total: int = 1) -> None:
        if self._live is not None:
            with self._lock:
                self._tasks[step] = self._live.add_task(step, total=max(total, 1))

    def advance(self, step: str) -> None:
        if self._live is not None and step in self._tasks:
            self._live.advance(self._tasks[step])

    def done(self, step: str, seconds: float) -> None:
        if not self.enabled:
            return
        if self._live is not None and step in self._tasks:
            task = self._tasks[step]
            self._live.update(task, completed=self._live.tasks[task].total,
                              description=f"[green]{step}[/] {seconds:.2f}s")
        elif self._live is None:
            print(f"  done {step} ({seconds:.2f} s)", file=sys.stderr, flush=True)

    def fail(self, step: str) -> None:
        if not self.enabled:
            return
        if self._live is not None and step in self._tasks:
            self._live.update(self._tasks[step], description=f"[red]{step} failed[/]")
        elif self._live is None:
            print(f"  FAILED {step}", file=sys.stderr, flush=True)
