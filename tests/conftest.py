import gc
import os
import signal
import sys
import warnings

# MuJoCo reads MUJOCO_GL when it is first imported: headless EGL for every test that
# renders, whichever test module imports mujoco first (as `hexcpg sim`/`demo` do).
os.environ.setdefault("MUJOCO_GL", "egl")

import subprocess

import cli_zygote
import hypothesis
import numpy as np
import pytest

# Every `python -m hexcpg.cli ...` a test starts forks from a process that has imported hexcpg and
# loaded its kernels once, and is otherwise the command a user runs (tests/cli_zygote.py): 1.5 CPU-s
# less a command, some 130 commands a run. Other processes start as before.
subprocess.Popen = cli_zygote.ZygotePopen  # type: ignore[misc]

# Hypothesis's 200 ms deadline per example is a wall-clock check of the host, not of the property:
# at idle priority beside the wall-clock part, one quaternion example took 320 ms (2026-12-25).
hypothesis.settings.register_profile("hexcpg", deadline=None)
hypothesis.settings.load_profile("hexcpg")


@pytest.fixture
def rng():
    return np.random.default_rng(20160801)


@pytest.fixture(autouse=True)
def _run_in_a_temporary_directory(tmp_path, monkeypatch):
    """Tests never write into the working tree (MuJoCo writes MUJOCO_LOG.TXT into the cwd)."""
    monkeypatch.chdir(tmp_path)


# The environment that makes a child start coverage (its subprocess patch, off in pyproject since
# the children run untraced; or COVERAGE_PROCESS_START set by hand): a wall-clock test drops it.
COVERAGE_CHILD_ENV = ("COVERAGE_PROCESS_CONFIG", "COVERAGE_PROCESS_START", "COVERAGE_CORE")


@pytest.fixture(autouse=True)
def _wall_clock_processes_untraced(request, monkeypatch):
    """A ``wallclock`` test measures real time: the processes it starts (`hexcpg robot`,
    `hexcpg emulate`, a twin) run without coverage's tracer, which slows a robot's 100 Hz loop
    (its READs cost 1.75 ms more beyond the wire, and a traced twin-check walked at half the
    simulation's speed) and would measure the tracer, not the robot. Their code is covered by the
    parallel part's in-process tests. The test itself runs untraced too (below).

    And this process's heap is frozen for the test: what runs here on the wall clock (an
    emulator's thread answering the bus, a robot's loop) is not a robot's, and a full collection
    over pytest's heap (every test module: 60-130 ms on CI) stalled it (a READ past the
    watchdog's 50 ms; an emulator that recorded a stop's goals 113 ms after the server sent them,
    against 11-34 ms in other walks). Frozen, the collector sees what the test makes."""
    if request.node.get_closest_marker("wallclock") is None:
        yield
        return
    for name in COVERAGE_CHILD_ENV:
        monkeypatch.delenv(name, raising=False)
    gc.collect()
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()


@pytest.fixture(autouse=True)
def _no_page_outlives_its_test(request):
    """Every page a test opened in a browser fixture (a Playwright ``BrowserContext``, or a
    ``Browser``'s contexts) is closed when the test ends, passed or failed. A failed test's page
    went on drawing the 3D view in software on the module's browser, and the next tests of the
    2-core machine timed it (CI, 2026-12-24: a walk that made no progress in 13.9 s)."""
    yield
    for value in list(request.node.funcargs.values()):
        contexts = getattr(value, "contexts", None)
        for ctx in contexts if isinstance(contexts, list) else [value]:
            pages = getattr(ctx, "pages", None)
            if not isinstance(pages, list):
                continue
            for page in pages:
                try:
                    page.close()
                except Exception as exc:  # a browser already gone: nothing left to draw
                    warnings.warn(f"{request.node.nodeid}: a page did not close: {exc}", stacklevel=1)


def pytest_collection_modifyitems(config, items):
    """Every ``wallclock`` test runs untraced in its own process as well (pytest-cov's
    ``no_cover``: coverage paused for the test, its threads included). An in-process emulator or
    server traced answers late: a dead-man stop measured 116 ms at the servos in CI (2026-12-23),
    where the tracer, not the robot, was measured."""
    for item in items:
        if item.get_closest_marker("wallclock") is not None:
            item.add_marker(pytest.mark.no_cover)


def _paused_coverage(item):
    """The tracer's controller (pytest-cov's, as its ``cov`` fixture reaches it) where ``item`` is
    marked ``no_cover`` in its file and coverage runs, else None (a wall-clock test's fixtures stay
    traced, as before: the part's coverage counts them)."""
    if item.get_closest_marker("no_cover") is None or item.get_closest_marker("wallclock") is not None:
        return None
    if not item.config.pluginmanager.hasplugin("_cov"):
        return None
    controller = item.config.pluginmanager.getplugin("_cov").cov_controller
    return controller if controller is not None and controller.started else None


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_setup(item):
    """A ``no_cover`` test's fixtures are set up untraced too (pytest-cov pauses the tracer for the
    test's call only): where a slow test's cost is its fixture (a module's walks, its fit), that
    is where the tracer cost it. Its lines are traced by other tests (tests/README.md)."""
    controller = _paused_coverage(item)
    if controller is None:
        yield
        return
    controller.pause()
    try:
        yield
    finally:
        controller.resume()


def _sigint_ignored_or_blocked() -> bool:
    """SIGINT's state in the kernel (a library's C code can change it without Python's knowing)."""
    with open("/proc/self/status") as status:
        masks = dict(line.split(":", 1) for line in status if line.startswith(("SigIgn", "SigBlk")))
    return any(int(v.strip(), 16) >> (signal.SIGINT - 1) & 1 for v in masks.values())


def _restore_sigint() -> None:
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def _sigint_as_from_a_terminal(request):
    """Every test runs with SIGINT at Python's handler and unblocked, as a program started from a
    terminal has it, and the processes it starts inherit that. A process started in the background
    by a non-interactive shell (`bash .ci/run &`) ignores SIGINT, and so do its children: pytest,
    xdist's workers and every `hexcpg` a test starts, which then outlived its Ctrl-C (a sweep ran
    to exit 0, an emulator did not stop). A test that leaves SIGINT ignored or blocked is named in
    a warning."""
    if _sigint_ignored_or_blocked():
        _restore_sigint()  # inherited from the process that started pytest
    yield
    if _sigint_ignored_or_blocked():
        _restore_sigint()
        warnings.warn(f"{request.node.nodeid} left SIGINT ignored or blocked; restored", stacklevel=1)


@pytest.fixture(autouse=True)
def _short_gil_switch_interval():
    """The emulators answer from a thread of the test's own process (a real servo, or
    ``hexcpg emulate``, is never in the client's process). dynamixel-sdk's client polls its
    port without sleeping, and CPython hands the GIL to a waiting thread only after the
    switch interval (5 ms): a status could then wait 5 ms per hand-over. Measured with the
    SDK reading one emulated servo 300 times beside 4 CPU hogs on the 2-core VM: the slowest
    read took 16 ms at 5 ms and 5 ms at 0.2 ms. (Longer stalls of the whole process, 100+ ms
    on CI, are what the patient SDK timeouts of tests/sdk_helpers.py are for.) The test's own
    process only: restored after each test."""
    old = sys.getswitchinterval()
    sys.setswitchinterval(2e-4)
    yield
    sys.setswitchinterval(old)


@pytest.fixture(autouse=True)
def _sdk_timeouts_on_the_quiet_clock(request, monkeypatch):
    """Outside the wall-clock tests, the SDK and the driver time their replies on
    :class:`quiet_clock.QuietClock`: a stall of this host while an in-process emulator answers is
    not a lost status (see tests/quiet_clock.py). The emulators this test starts are watched from
    their ``start``."""
    if request.node.get_closest_marker("wallclock") is not None:
        yield
        return
    import dynamixel_sdk.port_handler as sdk_port
    from quiet_clock import QuietClock

    from hexcpg.hardware.driver import DynamixelBus
    from hexcpg.hardware.emulator import Emulator

    clock, start = QuietClock(), Emulator.start

    def watched_start(emulator):
        clock.emulators.add(emulator)
        return start(emulator)

    monkeypatch.setattr(Emulator, "start", watched_start)
    monkeypatch.setattr(sdk_port.PortHandler, "getCurrentTime", lambda port: clock.now_ms())
    monkeypatch.setattr(DynamixelBus, "reply_clock", staticmethod(clock.now_s))
    yield


@pytest.fixture
def patient_sdk(monkeypatch):
    """The raw dynamixel-sdk beside an in-process emulator: see tests/sdk_helpers.py."""
    import sdk_helpers

    sdk_helpers.patient_sdk(monkeypatch)


def pytest_unconfigure(config):
    cli_zygote.shutdown()
