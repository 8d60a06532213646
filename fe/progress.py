"""Progress display for long steps (tqdm on stderr; silent when disabled)."""

from __future__ import annotations

import sys
import time
from contextlib import contextmanager
from typing import Iterable, Iterator, TypeVar

T = TypeVar("T")


def progress_bar(items: Iterable[T], desc: str, unit: str = "it", enabled: bool = True) -> Iterable[T]:
    """Wrap ``items`` in a tqdm bar when ``enabled``."""
    if not enabled:
        return items
    from tqdm import tqdm

    return tqdm(items, desc=desc, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)


@contextmanager
def step(message: str, enabled: bool = True) -> Iterator[None]:
    """Print ``message ...`` before a step and its wall time after it, on stderr."""
    if not enabled:
        yield
        return
    print(f"{message} ...", file=sys.stderr, flush=True)
    t0 = time.perf_counter()
    yield
    print(f"{message}: done in {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)


class _Silent:
    def update(self, n: int = 1) -> None:
        pass

    def close(self) -> None:
        pass


def counter(desc: str, unit: str, enabled: bool = True):
    """A running count (tqdm without a total) with ``update`` and ``close``; silent when disabled."""
    if not enabled:
        return _Silent()
    from tqdm import tqdm

    return tqdm(desc=desc, unit=unit, file=sys.stderr, leave=False, dynamic_ncols=True)
