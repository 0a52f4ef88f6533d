"""systemd notification (sd_notify): READY=1, WATCHDOG=1, STATUS=…, STOPPING=1.

A datagram to the unix socket named by NOTIFY_SOCKET (a leading '@' is the abstract
namespace). Outside systemd there is no socket and every call does nothing.
"""

from __future__ import annotations

import os
import socket


class Notifier:
    def __init__(self, environ: dict[str, str] | None = None) -> None:
        env = os.environ if environ is None else environ
        addr = env.get("NOTIFY_SOCKET", "")
        self._addr = "\0" + addr[1:] if addr.startswith("@") else addr
        usec = env.get("WATCHDOG_USEC", "")
        self.watchdog_period_s: float | None = int(usec) / 2e6 if usec.isdigit() and int(usec) > 0 else None

    @property
    def enabled(self) -> bool:
        return bool(self._addr)

    def notify(self, *fields: str) -> bool:
        """Send ``KEY=value`` lines; False (never an exception) when there is no systemd."""
        if not self._addr:
            return False
        try:
            with socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM) as sock:
                # never block the event loop: a receiver that does not read (a stuck manager, a
                # test) fills its queue (net.unix.max_dgram_qlen, 10 by default) and a blocking
                # send would stop the control loop there; the notification is dropped instead
                sock.setblocking(False)
                sock.sendto("\n".join(fields).encode("utf-8"), self._addr)
        except OSError:  # BlockingIOError among them
            return False
        return True
