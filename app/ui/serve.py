"""``narrowspace serve``: the browser app until Ctrl-C."""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence

from app.ui.app import NarrowspaceApp
from app.ui.security import is_loopback

FIRST_PLAN_WAIT_S = 600.0
"""serve() reports the first plan's time if it comes within this (it always should)."""
SIGNAL_POLL_S = 0.25
"""How often the main thread of ``serve`` wakes to take a Ctrl-C, seconds."""


def serve(
    scene_path: str | None = None,
    host: str = "127.0.0.1",
    port: int = 8080,
    urdf_path: str | None = None,
    allowed_hosts: Sequence[str] = (),
) -> None:
    """Run the browser app until Ctrl-C. Prints the URL; warns on a non-loopback host.

    ``allowed_hosts``: extra host names the page may be opened under (see
    :func:`app.ui.security.harden`), e.g. the machine's name when ``host="0.0.0.0"``.
    """
    ui_app = NarrowspaceApp(scene_path, host, port, urdf_path, allowed_hosts=allowed_hosts)
    if not is_loopback(host):
        print(
            f"narrowspace: warning: listening on {host}: anyone who can reach this machine "
            "on the network can open the app and control it (no authentication)",
            file=sys.stderr,
        )
    try:
        t0 = time.perf_counter()
        ui_app.start()
        print(f"narrowspace: open {ui_app.url}  (Ctrl-C to stop)", flush=True)
        if ui_app.compiling:
            print(
                "narrowspace: first run: the planner compiles in the background; the "
                "first plans run uncompiled...",
                flush=True,
            )
        # Short waits: Ctrl-C's SIGINT may land on another thread, and then only the
        # main thread's next return to Python raises KeyboardInterrupt (a long sleep or
        # wait would keep it asleep).
        deadline = t0 + FIRST_PLAN_WAIT_S
        while not ui_app.first_published.wait(SIGNAL_POLL_S) and time.perf_counter() < deadline:
            pass
        if ui_app.first_published.is_set():
            print(
                f"narrowspace: first plan shown ({time.perf_counter() - t0:.1f} s after start)",
                flush=True,
            )
        while True:
            time.sleep(SIGNAL_POLL_S)
    except KeyboardInterrupt:
        pass
    finally:
        ui_app.stop()
        print("narrowspace: stopped", flush=True)
