"""Safe output: write to a temporary file beside the target, rename when complete."""

from __future__ import annotations

import json
import os
import tempfile
from contextlib import contextmanager
from typing import Any, Iterator

from .errors import raise_if_interrupted


@contextmanager
def atomic_path(target: str | os.PathLike[str]) -> Iterator[str]:
    """A temporary path in the target's folder; renamed onto ``target`` only if the block succeeds.

    An exception (or an interrupt) leaves any earlier file at ``target`` untouched and removes the
    temporary file.
    """
    target = os.fspath(target)
    folder = os.path.dirname(os.path.abspath(target))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix="." + os.path.basename(target) + ".", suffix=".part", dir=folder)
    os.close(fd)
    try:
        yield tmp
        raise_if_interrupted()  # a stop signal whose exception was lost in a C callback
        if os.path.exists(tmp):  # mkstemp makes it 0600; give it the permissions a new file gets
            umask = os.umask(0)
            os.umask(umask)
            os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, target)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise


def write_json(target: str | os.PathLike[str], payload: Any) -> None:
    """Write ``payload`` as indented JSON, atomically."""
    with atomic_path(target) as tmp:
        with open(tmp, "w", encoding="utf-8") as fh:
            json.dump(payload, fh, indent=2)
            fh.write("\n")
