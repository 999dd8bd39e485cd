"""What every worker process of a server does: end when the server that started it ends.

A server stopped normally stops its workers. A server killed outright (SIGKILL, the
kernel's out-of-memory killer) cannot, and its spawned workers, blocked on queues
nobody writes to any more, would stay for good, each holding the learning code's
memory. :func:`exit_with_parent` starts a watch in the worker that ends it within
a second of its parent's end.
"""

from __future__ import annotations

import os
import threading

WATCH_S = 1.0


def exit_with_parent() -> None:
    """In a worker process: end this process within :data:`WATCH_S` of its parent's end."""
    parent = os.getppid()

    def watch() -> None:
        while not threading.Event().wait(WATCH_S):
            if os.getppid() != parent:  # re-parented: the server is gone
                os._exit(0)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()
