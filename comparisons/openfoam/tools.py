"""Finding and running the OpenFOAM executables (never through a shell).

Debian's OpenFOAM v1912 installs its binaries in ``/usr/bin``; they need
``WM_PROJECT_DIR`` (``/usr/share/openfoam``) to find ``etc/controlDict`` and the
function-object libraries.  :func:`environment` sets it when it is missing,
turns on OpenFOAM's floating-point trapping (``FOAM_SIGFPE``) so that a NaN ends
the run instead of being carried along, and, when running as root, sets the two
Open MPI variables that let ``mpirun`` start.
"""
from __future__ import annotations

import functools
import logging
import os
import re
import shutil
import subprocess
from collections import deque
from pathlib import Path

from slosh.errors import MissingDependency, NumericalFailure

log = logging.getLogger("slosh.vof")

INSTALL_HINT = "install OpenFOAM v1912 with: apt-get install -y openfoam"
DEFAULT_PROJECT_DIR = "/usr/share/openfoam"


def find(program: str) -> str:
    """Absolute path of an OpenFOAM (or MPI) executable, or :class:`MissingDependency`."""
    path = shutil.which(program)
    if path is None:
        raise MissingDependency(f"the VOF method needs OpenFOAM's '{program}', which is not on PATH; {INSTALL_HINT}")
    return path


def available() -> bool:
    """Whether ``interFoam`` is on PATH (what the tests skip on)."""
    return shutil.which("interFoam") is not None


def environment(n_processes: int = 1, cwd: Path | None = None) -> dict[str, str]:
    env = dict(os.environ)
    if cwd is not None:
        env["PWD"] = str(Path(cwd).resolve())     # OpenFOAM warns when PWD is not the working directory
    if "WM_PROJECT_DIR" not in env:
        if not Path(DEFAULT_PROJECT_DIR, "etc", "controlDict").exists():
            raise MissingDependency(f"WM_PROJECT_DIR is not set and {DEFAULT_PROJECT_DIR} does not hold an "
                                    f"OpenFOAM installation; {INSTALL_HINT}")
        env["WM_PROJECT_DIR"] = DEFAULT_PROJECT_DIR
    env["FOAM_SIGFPE"] = "true"
    env.setdefault("OMP_NUM_THREADS", "1")
    if n_processes > 1 and hasattr(os, "geteuid") and os.geteuid() == 0:
        env["OMPI_ALLOW_RUN_AS_ROOT"] = "1"
        env["OMPI_ALLOW_RUN_AS_ROOT_CONFIRM"] = "1"
    return env


def command(program: str, case_dir: Path, args: list[str] = (), n_processes: int = 1) -> list[str]:
    """The argument list for one OpenFOAM application (``mpirun`` when parallel)."""
    cmd = [find(program), "-case", str(Path(case_dir).resolve()), *args]
    if n_processes > 1:
        mpirun = find("mpirun")
        flags = ["--allow-run-as-root"] if hasattr(os, "geteuid") and os.geteuid() == 0 else []
        if _open_mpi(mpirun):
            # yield instead of busy-polling and do not pin ranks to cores: on a machine whose
            # cores are shared with other jobs this made a 2-process run 3x faster (measured)
            flags += ["--oversubscribe", "--bind-to", "none", "--mca", "mpi_yield_when_idle", "1"]
        return [mpirun, *flags, "-np", str(int(n_processes)), *cmd, "-parallel"]
    return cmd


@functools.lru_cache(maxsize=4)
def _open_mpi(mpirun: str) -> bool:
    try:
        out = subprocess.run([mpirun, "--version"], capture_output=True, text=True, timeout=30, check=False)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return "Open MPI" in out.stdout + out.stderr


def tail(path: Path, n: int = 30) -> str:
    try:
        with open(path, errors="replace") as fh:
            return "".join(deque(fh, maxlen=n))
    except OSError:
        return "(no log)"


def run_tool(program: str, case_dir: Path, args: list[str] = (), log_name: str | None = None,
             n_processes: int = 1, timeout: float | None = 3600) -> Path:
    """Run a utility to completion with its output in ``case_dir/log.<name>``.

    A non-zero exit raises :class:`NumericalFailure` with the last 30 log lines.
    """
    case_dir = Path(case_dir)
    logfile = case_dir / f"log.{log_name or program}"
    cmd = command(program, case_dir, list(args), n_processes)
    log.debug("running %s", cmd)
    with open(logfile, "w") as fh:
        proc = subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, env=environment(n_processes, case_dir),
                              cwd=case_dir, timeout=timeout, check=False)
    if proc.returncode != 0:
        raise NumericalFailure(f"OpenFOAM {program} failed (exit {proc.returncode}); last lines of {logfile}:\n"
                               + tail(logfile))
    return logfile


def version(logfile: Path) -> dict[str, str]:
    """OpenFOAM version and build from an application's banner (Debian's v1912 prints
    ``Build  : OPENFOAM=1912 patch=200626`` and an empty ``Version:``)."""
    out = {}
    try:
        head = Path(logfile).read_text(errors="replace")[:4000]
    except OSError:
        return out
    m = re.search(r"Version:\s*(v?\d[\w.]*)", head)
    if m:
        out["openfoam"] = m.group(1)
    m = re.search(r"^Build\s*:\s*(.+)$", head, flags=re.M)
    if m:
        out["openfoam_build"] = m.group(1).strip()
        api = re.search(r"OPENFOAM=(\d+)", m.group(1))
        if api and "openfoam" not in out:
            out["openfoam"] = f"v{api.group(1)}"
    return out
