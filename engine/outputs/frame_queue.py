"""Frames handed over on the main thread and handled on background threads.

The frame loop renders on the main thread while files are encoded beside it
(deflate and Pillow's encoders release the GIL), with at most ``depth``
frames waiting. The first error a worker meets is kept and re-raised on the
main thread at the next :meth:`FrameQueue.put` or :meth:`FrameQueue.flush`;
after it, workers drain the queue without handling frames.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np

from engine.sim.timing import MedianMeter


class FrameQueue:
    """Background workers for frames; subclasses define :meth:`_handle`.

    Attributes:
        handled: frames handled so far, over every worker.
        handle_ms: the wall time [ms] a worker takes to handle one frame
            (for ``--profile``: encoding overlaps the next frames, so it is
            not part of a frame's time unless the queue fills).
    """

    #: Short name of the output, for messages and the profile.
    name = "frames"

    def __init__(self, name: str, threads: int = 1, depth: int = 4):
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._lock = threading.Lock()
        self._threads = [threading.Thread(target=self._work, name=f"{name}-{k}", daemon=True)
                         for k in range(max(1, threads))]
        self.handled = 0
        self.handle_ms = MedianMeter()

    def __enter__(self) -> "FrameQueue":
        self._start()
        return self

    def __exit__(self, *exc) -> None:
        """Wait for every queued frame; re-raise the first worker error unless an exception is leaving."""
        self._stop()
        if self._error is not None and exc[0] is None:
            raise self._error

    def _start(self) -> None:
        for thread in self._threads:
            thread.start()

    def _stop(self) -> None:
        """Let every worker finish the queue, then end."""
        for _ in self._threads:
            self._queue.put(None)
        for thread in self._threads:
            thread.join()

    @property
    def handling_ms(self) -> dict:
        """``{name: handle_ms}``, as :attr:`engine.outputs.Outputs.handling_ms` gives it for several outputs."""
        return {self.name: self.handle_ms}

    def put(self, index: int, image: np.ndarray) -> None:
        """Queue frame ``index``: (H, W, 3) or (H, W, 4) uint8; blocks while ``depth`` frames wait."""
        if self._error is not None:
            raise self._error
        self._queue.put((index, image))

    def flush(self) -> None:
        """Wait until every queued frame is handled; re-raise a worker's error."""
        self._queue.join()
        if self._error is not None:
            raise self._error

    def _handle(self, index: int, image: np.ndarray) -> None:
        """Handle one frame (a worker thread)."""
        raise NotImplementedError

    def _work(self) -> None:
        while True:
            item = self._queue.get()
            try:
                if item is None:
                    return
                if self._error is None:
                    try:
                        start = time.perf_counter()
                        self._handle(*item)
                        with self._lock:
                            self.handled += 1
                            self.handle_ms.add(1e3 * (time.perf_counter() - start))
                    except BaseException as error:  # reported on the main thread
                        with self._lock:
                            self._error = self._error or error
            finally:
                self._queue.task_done()
