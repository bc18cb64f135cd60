"""Run an iterator one step ahead in a worker thread, so two stages of the pipeline share the two cores.

The compiled kernels release the GIL (``nogil``), as does numpy's random generation: while the
consumer applies the sensor errors to one chunk, the worker computes the next chunk of truth.
Order and values are unchanged (one producer, one consumer, a FIFO); an exception in the producer
is raised in the consumer; closing the consumer's generator stops the producer.
"""

from __future__ import annotations

import contextlib
import queue
import threading
from collections.abc import Iterator
from typing import TypeVar

T = TypeVar("T")
_DONE = object()
_POLL_S = 0.1


def prefetch(source: Iterator[T], *, depth: int = 2) -> Iterator[T]:
    """The items of ``source``, produced in a worker thread at most ``depth`` items ahead."""
    items: queue.Queue = queue.Queue(maxsize=depth)
    stop = threading.Event()

    def produce() -> None:
        try:
            for item in source:
                while not stop.is_set():
                    try:
                        items.put((item, None), timeout=_POLL_S)
                        break
                    except queue.Full:
                        continue
                if stop.is_set():
                    return
            items.put((_DONE, None))
        except BaseException as exc:  # handed to the consumer
            items.put((_DONE, exc))

    worker = threading.Thread(target=produce, name="inssim-prefetch", daemon=True)
    worker.start()
    try:
        while True:
            item, error = items.get()
            if error is not None:
                raise error
            if item is _DONE:
                return
            yield item
    finally:
        stop.set()
        while worker.is_alive():
            with contextlib.suppress(queue.Empty):
                items.get(timeout=_POLL_S)
        worker.join()
