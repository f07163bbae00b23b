"""Small helpers the test modules share (import as ``from tests.helpers import ...``)."""

from __future__ import annotations

import time
from collections.abc import Callable


def wait_for(condition: Callable[[], object], timeout: float = 20.0, interval: float = 0.05) -> bool:
    """Poll ``condition()`` every ``interval`` seconds until it is true (True) or ``timeout`` passes (False)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(interval)
    return False
