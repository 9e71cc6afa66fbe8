"""glory_bringup.scheduling.lift_niceness on a real process: a child niced +10 in two threads
(as a display node) is brought back to the runner's niceness in every thread at the stop; a
process that is gone is said so (False), and a thread already at or below it is left alone."""

import os
import subprocess
import sys
import textwrap

from glory_bringup.scheduling import lift_niceness
from glory_testing import wait_for
import pytest

pytestmark = pytest.mark.slow

CHILD = textwrap.dedent(
    """
    import os, sys, threading
    os.nice(10)
    threading.Thread(target=sys.stdin.read, daemon=True).start()
    print('ready', flush=True)
    sys.stdin.read()
    """
)


def _nices(pid: int) -> list[int]:
    tids = [int(t) for t in os.listdir(f'/proc/{pid}/task')]
    return [os.getpriority(os.PRIO_PROCESS, tid) for tid in tids]


def test_a_niced_process_is_lifted_to_the_runners_niceness_in_every_thread():
    base = os.nice(0)
    proc = subprocess.Popen(
        [sys.executable, '-c', CHILD], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout.readline().strip() == 'ready'
        wait_for(lambda: len(_nices(proc.pid)) == 2, 10)
        assert _nices(proc.pid) == [min(base + 10, 19)] * 2
        lifted = lift_niceness(proc.pid, base)
        if os.geteuid() != 0 and not lifted:
            pytest.skip('lowering a niceness is not permitted here (needs root or CAP_SYS_NICE)')
        assert lifted
        assert _nices(proc.pid) == [base, base]
        # at or below already: left alone, and True
        assert lift_niceness(proc.pid, base + 5)
        assert _nices(proc.pid) == [base, base]
    finally:
        proc.stdin.close()
        proc.wait(10)
    assert not lift_niceness(proc.pid, base)  # gone
