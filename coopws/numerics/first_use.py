"""A first use on two cores: what a new system's first solve needs compiled (its kernels, the lane
tracker where numba's cache lacks it), shared between this process and a helper process."""

from __future__ import annotations

import select
import subprocess
import sys
from typing import TYPE_CHECKING

from ..model.robot_files import load_robot
from .kernels import compile_aside, kernel_path, kernels_for, kernels_ready, write_kernels
from .start import sampled
from .systems import ik_system
from .tracker import TRACK_RANGE_SIG, track_range
from .tracking import compile_trackers

if TYPE_CHECKING:
    from .systems import PolynomialSystem

# the helper process: the lane tracker first (compiled at its import unless numba's cache has it;
# it needs no kernel module, which the first process is still writing), a line on stdout when it
# is in the cache, then, told that the module is written, its share of the kernels
# (``kernels.compile_aside``)
_COMPILE_FOR_START = (
    "import sys; from coopws.numerics import lanes; print('lanes', flush=True); "
    "from coopws.numerics.kernels import compile_aside; "
    "sys.stdin.readline() and compile_aside(sys.argv[1], sys.argv[2] == 'none')"
)
HELPER_TIMEOUT_S = 600
LANE_TRACKER = "coopws.numerics.lanes"


def prepare_first_use(system: PolynomialSystem) -> None:
    """Compile what a first use of ``system`` needs on two cores: a helper process compiles into
    numba's cache the lane tracker (unless ``make install`` put it there) while this process writes
    the kernel module, then for a total-degree start the total-degree functions, then the parameter
    homotopy's from the last one back (``kernels.compile_aside``, each function compiled by one of
    the two processes only); this process meanwhile the parameter homotopy's from the first on
    and, for a total-degree start or a homotopy without lane steps, the scalar tracker. Then it
    waits for the lane tracker, takes what is left of the total-degree functions from the other end
    (loading from the cache what the helper has finished) and stops the helper. A start from a
    witness or a sample within a root bound (``_solve_start``) runs no total-degree homotopy. Only
    for a system whose kernels are not compiled yet (``kernels.kernels_ready``), in a process that
    has not loaded the lane tracker: in one that has (a study, a server, a test run), the kernels
    compile here as they are first needed."""
    if kernels_ready(system) or LANE_TRACKER in sys.modules:
        # sharing the kernels alone with a helper: ~1 s sooner, 5–14 s more CPU (BENCHMARKS.md)
        return
    # a witness or a root bound (a generic arm) spares the total-degree run; should a special
    # arm need it, its kernels compile then
    no_total_degree = system.witness is not None or sampled(system)
    path = kernel_path(system)
    helper = subprocess.Popen(
        [
            sys.executable,
            "-c",
            _COMPILE_FOR_START,
            str(path),
            "none" if no_total_degree else "total-degree",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        write_kernels(system)  # ~1 s of sympy while the helper compiles the lane tracker
        try:
            helper.stdin.write("written\n")
            helper.stdin.flush()
        except BrokenPipeError:  # a helper that stopped early: reported below, not fatal
            pass
        kernels = kernels_for(system)
        if not no_total_degree or kernels.param.steps.lanes is None:  # the scalar tracker's paths
            track_range.compile(TRACK_RANGE_SIG)
        # the lane tracker compiled here too would only double the helper's work
        ready = select.select([helper.stdout], [], [], HELPER_TIMEOUT_S)[0]
        if not ready or helper.stdout.readline() != "lanes\n":
            print("coopws: the compiling helper process stopped early", file=sys.stderr)
        compile_aside(path, no_total_degree, from_the_end=True)
    finally:  # an interrupt, or a helper past its time: nothing of it is needed any more
        helper.kill()
        helper.wait()
        try:
            helper.stdin.close()
        except BrokenPipeError:  # the line a helper that stopped early never read
            pass
        helper.stdout.close()


# one arm of each kind whose shared kernels serve every arm of the kind (``systems.ik_system``):
# every 3-joint spatial arm, every planar 2-joint arm
SHARED_POSITION_ARMS = ("puma3", "planar2")
_COMPILE_SHARED_POSITION_KERNELS = (
    "from coopws.numerics.first_use import compile_shared_position_kernels; "
    "compile_shared_position_kernels()"
)


def compile_at_install() -> None:
    """What ``make install`` compiles once so that a first solve need not: the trackers every
    system shares (here) and, in a process beside this one, the position arms' shared kernels
    (``compile_shared_position_kernels``). Into numba's cache and the kernel cache
    (``$COOPWS_CACHE``)."""
    beside = subprocess.Popen([sys.executable, "-c", _COMPILE_SHARED_POSITION_KERNELS])
    try:
        compile_trackers()
    finally:
        status = beside.wait()
    if status != 0:
        raise RuntimeError(f"compiling the position arms' shared kernels failed (exit {status})")


def compile_shared_position_kernels() -> None:
    """The shared kernels with which any 3-joint or planar 2-joint arm's first use answers at once
    (its own kernels then compile in the background)."""
    for name in SHARED_POSITION_ARMS:
        kernels_for(ik_system(load_robot(name), shared=True))
