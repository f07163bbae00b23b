"""One file watcher for the viewer and the CLI: notice when a file is written or replaced.

    FileWatcher(path, on_change, report=viewer.set_status).start()

It compares the file's (size, mtime) signature every ``interval`` seconds, in a thread of its
own, and calls ``on_change(path)`` once per new version. ``her-lab view run.npz`` reloads a
re-recorded file with it, ``her-lab view RUN_DIR`` replays each new epoch's checkpoint, and
the CLI waits for a run's first checkpoint with ``wait_for_file``. What happened is reported
where the learner looks: the viewer's status line while a browser is open, the terminal too.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

from her_lab.runs import file_signature


class FileWatcher:
    """Call ``on_change(path)`` each time the file at ``path`` changes after this watcher was made.

    ``on_change`` returns a line to report (or None). An exception of ``errors`` is reported
    instead ("could not read ...") and, with ``retry``, the same version is tried again at the
    next poll (a file caught mid-write); without, the watcher waits for the next version."""

    def __init__(self, path: Path, on_change: Callable[[Path], str | None], interval: float = 1.0,
                 report: Callable[[str], None] = print, errors: tuple[type[BaseException], ...] = (OSError, ValueError),
                 retry: bool = False):
        self.path, self.on_change, self.interval, self.report = Path(path), on_change, interval, report
        self.errors, self.retry = errors, retry
        self._signature = file_signature(self.path)
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def poll(self) -> bool:
        """Take in the file if it changed since the last poll; True if it was taken in."""
        signature = file_signature(self.path)
        if signature is None or signature == self._signature:
            return False  # unchanged, or gone for a moment while it is being replaced
        self._signature = signature
        try:
            said = self.on_change(self.path)
        except self.errors as err:
            if self.retry:
                self._signature = None
            self.report(f"could not read {self.path.name} ({err}){'; retrying' if self.retry else ''}")
            return False
        if said:
            self.report(said)
        return True

    def start(self) -> "FileWatcher":
        self._thread = threading.Thread(target=self._loop, name=f"her_lab-watch-{self.path.name}", daemon=True)
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=30)

    def _loop(self) -> None:
        while not self._stop.wait(self.interval):
            self.poll()


def wait_for_file(path: Path, interval: float = 2.0, timeout: float | None = None) -> bool:
    """Block until ``path`` exists (a run's first checkpoint, say); False if ``timeout`` passed first."""
    deadline = None if timeout is None else time.monotonic() + timeout
    while not Path(path).exists():
        if deadline is not None and time.monotonic() >= deadline:
            return False
        time.sleep(interval)
    return True


__all__ = ["FileWatcher", "wait_for_file"]
