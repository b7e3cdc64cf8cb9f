"""Ending a process in which pythonfmu 0.7 FMUs ran, without corrupting its heap.

pythonfmu 0.7 (pythonfmu-export/src/pythonfmu/PySlaveInstance.cpp) keeps its state in a static
std::shared_ptr<PyState> per FMU library and resets it in a destructor function,
onLibraryUnload -> finalizePythonInterpreter(): pyState = nullptr. A library still loaded at
exit (always: its STB_GNU_UNIQUE symbols make it NODELETE, dlclose cannot unload it) meets
exit() in this order: the static destructors run first (registered with __cxa_atexit; they
free the shared_ptr's control block and leave the pointer), then _dl_fini runs
onLibraryUnload, whose reset decrements the use count inside the freed block, 8 bytes in: the
bk pointer of a chunk in a free list, now off by one. The next unlink of that chunk aborts:
"corrupted double-linked list" (exit 134, about one process in two with six FMUs loaded;
valgrind: "Invalid read of size 4 at finalizePythonInterpreter, by _dl_fini; 8 bytes inside a
block of size 128 free'd by __run_exit_handlers"). Calling finalizePythonInterpreter()
ourselves from an atexit handler, while the shared_ptr is alive, releases the state in order;
the two later resets then see a null pointer and do nothing.

The master calls :func:`release_pythonfmu_state` at exit (``orchestrator.fmi``); every valvesim
FMU registers it too in a Python host (fmpy, libcosimpy, a notebook), so our FMUs end cleanly in
any Python master. A C master (whose interpreter pythonfmu itself starts and finalises at exit)
should call the library's ``finalizePythonInterpreter()`` after freeing its instances and before
returning from main (``tests/cmaster.c`` does). This file imports nothing of valvesim.
"""
from __future__ import annotations

import atexit
import ctypes
import os
import sys

_REGISTERED = False


def release_pythonfmu_state() -> int:
    """Reset the state of every loaded pythonfmu library (``finalizePythonInterpreter``), as
    its own unload would, but while that state is still alive. Run at exit;
    safe to call more than once, and no instance may be made afterwards. Returns how many
    libraries it reset."""
    if not sys.platform.startswith("linux"):
        return 0

    class _PhdrInfo(ctypes.Structure):  # the head of struct dl_phdr_info
        _fields_ = [("dlpi_addr", ctypes.c_void_p), ("dlpi_name", ctypes.c_char_p)]

    visit = ctypes.CFUNCTYPE(ctypes.c_int, ctypes.POINTER(_PhdrInfo), ctypes.c_size_t,
                             ctypes.c_void_p)
    loaded = []

    def collect(info, size, data):
        if info.contents.dlpi_name:
            loaded.append(info.contents.dlpi_name)
        return 0

    ctypes.CDLL(None).dl_iterate_phdr(visit(collect), None)
    count = 0
    for name in loaded:
        if b"/binaries/linux" not in name:  # FMU libraries only (FMI 2.0's layout)
            continue
        try:  # RTLD_NOLOAD: the object already loaded under that name, never a new load
            lib = ctypes.CDLL(os.fsdecode(name), mode=os.RTLD_NOLOAD | os.RTLD_LAZY)
            reset, _ = lib.finalizePythonInterpreter, lib.fmi2Instantiate
        except (OSError, AttributeError):  # not pythonfmu's
            continue
        reset.restype, reset.argtypes = None, []
        reset()
        count += 1
    return count


def register_in_python_host() -> bool:
    """Register :func:`release_pythonfmu_state` at exit once per process, if the process is a
    Python interpreter (not a C master, whose interpreter pythonfmu finalises itself during
    exit, when a reset from inside it would free the state twice). True if registered now."""
    global _REGISTERED
    if _REGISTERED:
        return False
    try:
        exe = os.path.basename(os.readlink("/proc/self/exe"))
    except OSError:
        return False
    if not exe.startswith("python"):
        return False
    atexit.register(release_pythonfmu_state)
    _REGISTERED = True
    return True
