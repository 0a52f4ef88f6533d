"""The ground-station guard, assembled: signing policy, identity gate, and the signing state's
persistence (the only I/O here: the state file and the key file, from one asyncio task).

``autopilot.app.service_parts`` builds one :class:`GcsGuard` per run: it gives the hub its
policy and the ground station its gate, and runs :meth:`GcsGuard.keep` while the service runs.
The signing timestamp is saved every :data:`SAVE_PERIOD_S` while it moves (the spec asks for at
least once a minute) and at the end, so a restart never reuses a timestamp.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
import time
from collections.abc import AsyncIterator, Callable, Sequence
from pathlib import Path
from typing import Any

from autopilot.gcs.identity import GcsGate
from autopilot.gcs.security import GcsSecurity, exposed_links
from autopilot.gcs.signing import SigningPolicy, SigningState
from autopilot.gcs.signing_files import (
    SIGNING_STATE_FILE,
    load_signing_state,
    save_signing_state,
    write_key_file,
)
from autopilot.gcs.statefiles import StateReport

__all__ = ["SAVE_PERIOD_S", "GcsGuard"]

log = logging.getLogger("autopilot.gcs.guard")

SAVE_PERIOD_S = 10.0
UNSIGNED_WARNING = "UNSIGNED: anyone on the link can command this ROV"


class GcsGuard:
    def __init__(
        self,
        security: GcsSecurity,
        state_dir: Path,
        report: StateReport,
        *,
        links: Sequence[str],
        system_id: int,
        component_id: int,
        warn_unsigned: bool = False,
        clock_unix_s: Callable[[], float] = time.time,
    ) -> None:
        self.security = security
        self.state_path = state_dir / SIGNING_STATE_FILE
        self.clock_unix_s = clock_unix_s
        state = load_signing_state(self.state_path, report) if security.signing else SigningState()
        self.policy = SigningPolicy(security.key, state, now_unix_s=clock_unix_s())
        self.gate = GcsGate(
            allowed_sysids=security.allowed_sysids,
            signing=security.signing,
            system_id=system_id,
            component_id=component_id,
        )
        self.exposed = exposed_links(links) if not security.signing else []
        if warn_unsigned and self.exposed:
            self.gate.warning = UNSIGNED_WARNING

    def hub_kwargs(self) -> dict[str, Any]:
        return {
            "signing": self.policy,
            "unsigned_read_only": self.security.unsigned_read_only,
            "trusted_sysids": self.security.allowed_sysids,
            "on_key_rotated": self._key_rotated,
        }

    # ----------------------------------------------------------------- persistence

    def _key_rotated(self, policy: SigningPolicy) -> None:
        key, path = policy.key, self.security.key_file
        if key is None or path is None:
            return
        try:
            write_key_file(path, key, overwrite=True)
            policy.key_changed = False
            log.warning("signing key rotated; written to %s", path)
        except OSError as exc:  # the new key holds until a restart; the old file then wins
            log.error("signing key rotated but not written to %s: %s", path, exc)
        self.save()

    def save(self) -> None:
        self.policy.advance_clock(self.clock_unix_s())
        state = self.policy.take_state()
        if state is None:
            return
        try:
            save_signing_state(self.state_path, state)
        except OSError as exc:
            self.policy.dirty = True  # try again at the next period
            log.warning("signing state not saved to %s: %s", self.state_path, exc)

    @contextlib.asynccontextmanager
    async def keep(self) -> AsyncIterator[None]:
        """Save the signing state periodically while the body runs, and once at the end."""
        if not self.policy.enabled:
            yield
            return

        async def loop() -> None:
            while True:
                await asyncio.sleep(SAVE_PERIOD_S)  # a period, not synchronisation
                self.save()

        task = asyncio.get_running_loop().create_task(loop(), name="signing state")
        try:
            yield
        finally:
            task.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await task
            self.save()

    def summary(self, hub: Any) -> str:
        drops: dict[str, int] = {}
        for stats in hub.stats.values():
            for k, v in stats.signing_drops.items():
                drops[k] = drops.get(k, 0) + v
        evicted = sum(s.evicted for s in hub.stats.values())
        g = self.gate
        parts = [f"signing {'on' if self.policy.enabled else 'off'}"]
        if self.policy.enabled:
            parts.append("dropped " + " ".join(f"{k}={v}" for k, v in drops.items()))
            parts.append(f"accepted signed={self.policy.accepted_signed}")
        parts.append(f"refused={sum(g.refused.values())} rate_limited={sum(g.rate_limited.values())}")
        parts.append(f"evicted={evicted}")
        return "gcs security: " + "; ".join(parts)
