"""The benchmarks' one way of timing: call once (to compile), then the median of repeats."""

import statistics
import time


def median_time(fn, repeats: int) -> float:
    """Median wall time of `fn()` over `repeats` calls after a first, untimed one; `fn` must
    block until its results are ready."""
    fn()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)
