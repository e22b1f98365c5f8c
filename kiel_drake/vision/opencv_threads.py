"""OpenCV on one thread for the small images of a closed loop.

OpenCV splits many calls (colour conversion, template matching, filters) over a thread
pool whose idle threads keep spinning for a while after each call. Inside a simulation the
cores are busy already (the software renderer's threads, the plant), and the spinning takes
the renderer's time: measured on this 2-core machine, the spanner loop (two 512² cameras,
tracking at 10 Hz) took 8.9–9.9 s a trial with one OpenCV thread against 12.8–13.4 s with
two, at the same CPU time; one thread only inside the tracker's update gained 5–10 %. The
arrangement and boundary loops, which render few frames, ran the same either way.
:func:`single_threaded_opencv` sets one thread for a block and restores the count (setting
it costs about a microsecond). Not in the report: an implementation detail.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager

import cv2

__all__ = ["single_threaded_opencv"]


@contextmanager
def single_threaded_opencv() -> Iterator[None]:
    """Run the block with OpenCV on one thread; the thread count is restored after it."""
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)
