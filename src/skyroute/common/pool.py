"""Worker threads shared by the short parallel steps (live-airspace updates).

A step of a few milliseconds cannot afford to start and join threads each time
(about a millisecond): :func:`shared_pool` keeps one pool per size for the process.
The work given to it must release the GIL (numba ``nogil`` kernels) to run in parallel.
"""

from __future__ import annotations

import functools
from concurrent.futures import ThreadPoolExecutor

__all__ = ["shared_pool"]


@functools.lru_cache(maxsize=8)
def shared_pool(threads: int) -> ThreadPoolExecutor:
    """The process's pool of ``threads`` worker threads (made on first use, then reused).

    Examples
    --------
    >>> shared_pool(2) is shared_pool(2)
    True
    >>> list(shared_pool(2).map(abs, [-1, 2, -3]))
    [1, 2, 3]
    """
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="skyroute")
