"""The processes' SIGINT/SIGTERM handling (swarm/cli/process.py `stop_signals`): inside the block a signal
calls `stop` on the loop; after it the handlers from before are back and no wake-up fd is left
pointing at the loop's pipe, so a signal while `asyncio.run` closes the loop finds no closed pipe."""

from __future__ import annotations

import asyncio
import os
import signal

from swarm.cli.process import STOP_SIGNALS, stop_signals


def test_a_signal_in_the_block_calls_stop_and_the_old_handlers_come_back() -> None:
    seen: list[int] = []

    def before(signum: int, frame: object) -> None:
        seen.append(signum)

    old = {sig: signal.signal(sig, before) for sig in STOP_SIGNALS}
    try:

        async def node() -> tuple[bool, int]:
            stop = asyncio.Event()
            with stop_signals(stop.set):
                os.kill(os.getpid(), signal.SIGTERM)
                await asyncio.wait_for(stop.wait(), 5.0)
            # After the block: no wake-up fd of this loop is left (set_wakeup_fd returns the old one).
            wakeup = signal.set_wakeup_fd(-1)
            return stop.is_set(), wakeup

        stopped, wakeup = asyncio.run(node())
        assert stopped
        assert wakeup == -1, "the loop's wake-up fd outlived the block"
        assert all(signal.getsignal(sig) is before for sig in STOP_SIGNALS)
        assert seen == []  # the loop's handler took the signal, not the one from before
        os.kill(os.getpid(), signal.SIGTERM)  # after the block: the one from before again
        assert seen == [signal.SIGTERM]
    finally:
        for sig, handler in old.items():
            signal.signal(sig, handler)
