"""DebouncedSaver: one state file written off the caller's thread, a moment after it changed.

``mark()`` says the state changed; a writer thread writes ``text()`` to the file ``delay_s``
later (every change in that window lands in one write: temp file, fsync, rename, fsync the
directory, quad_sitl.params.files.atomic_write_text), so a flood of changes costs the 400 Hz
tick nothing. ``flush()`` writes now if anything is unwritten; ``close()`` stops the writer and
flushes (a later ``mark()`` writes at once), and an atexit hook flushes any saver left open. A
kill -9 loses at most the changes of the last window and never leaves a torn file. Used by the
parameter store (params.parm) and the mission protocol (missions.json).
"""

from __future__ import annotations

import atexit
import threading
import time
import weakref
from pathlib import Path
from typing import Callable


class DebouncedSaver:
    def __init__(self, path, text: Callable[[], str], delay_s: float, name: str = "state-writer"):
        self.path = Path(path)
        self.delay_s = delay_s
        self.name = name
        self.saves = 0                          # files written (a flood of changes is one or two)
        self._text = text                       # the file's content now (takes its owner's lock)
        self._lock = threading.Lock()           # dirty / writer / closed
        self._wake = threading.Condition(self._lock)
        self._write_lock = threading.Lock()     # one write at a time (writer thread, flush, owner)
        self._dirty = False
        self._writer: threading.Thread | None = None
        self._closed = False

    @property
    def dirty(self) -> bool:
        """Changes not yet on disk."""
        return self._dirty

    @property
    def exclusive(self) -> threading.Lock:
        """Held, no write runs (the owner may remove or replace the file meanwhile)."""
        return self._write_lock

    def mark(self) -> None:
        """The state changed: written within ``delay_s`` (at once after ``close()``)."""
        with self._lock:
            self._dirty = True
            closed = self._closed
            if not closed and self._writer is None:
                self._writer = threading.Thread(target=self._write_later, name=self.name, daemon=True)
                self._writer.start()
                _OPEN.add(self)
        if closed:
            self.flush()

    def forget(self) -> None:
        """Drop what is unwritten (with ``exclusive`` held: the owner removes the file)."""
        with self._lock:
            self._dirty = False

    def _write_later(self) -> None:
        """One debounce window: wait (close() cuts it short), write what changed, end."""
        deadline = time.monotonic() + self.delay_s
        with self._lock:
            while not self._closed and (left := deadline - time.monotonic()) > 0:
                self._wake.wait(left)
        try:
            self.flush()
        except OSError:
            pass                                # still dirty: the next mark, flush or close tries again
        with self._lock:
            self._writer = None
            again = self._dirty and not self._closed
        if again:
            self.mark()                         # changed while we were writing

    def flush(self) -> None:
        """Write now if anything is unwritten (a no-op otherwise)."""
        from quad_sitl.params.files import atomic_write_text

        with self._write_lock:
            with self._lock:
                if not self._dirty:
                    return
                self._dirty = False
            try:
                self.path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_text(self.path, self._text())
            except OSError:
                with self._lock:
                    self._dirty = True          # kept for the next try; the old file is intact
                raise
            self.saves += 1

    def close(self) -> None:
        """Stop the writer and flush."""
        with self._lock:
            self._closed = True
            self._wake.notify_all()
            writer = self._writer
        if writer is not None and writer is not threading.current_thread():
            writer.join()
        self.flush()
        _OPEN.discard(self)


_OPEN: "weakref.WeakSet[DebouncedSaver]" = weakref.WeakSet()


@atexit.register
def _flush_open_savers() -> None:
    """A script that never closed its store still gets its last changes written at exit."""
    for saver in list(_OPEN):
        try:
            saver.flush()
        except OSError:
            pass
