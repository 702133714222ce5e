"""A single-node SLURM cluster on this host, for tests (Debian's ``slurm-wlm`` and ``munge``).

Everything lives under one folder the caller gives (a pytest tmp dir): slurm.conf, the munge
key and socket, the controller's state, slurmd's spool, the daemons' logs. The cluster has
no accounting (``accounting_storage/none``: ``sacct`` has nothing to ask, like many small
clusters), forgets a finished job ``MinJobAge=300`` s after it ends (SLURM's default, as on
real clusters: ``squeue`` no longer lists it then, so the final states are read from the
controller's log, :meth:`exit_statuses`), and schedules memory as a consumable resource
(``CR_Core_Memory``, the node's ``RealMemory`` as ``slurmd -C`` measures it): a job gets the
memory it asks for (``--mem``, the rule's ``mem_mb``) and waits while the node lacks it. The
partition is the default one, so the profile runs without naming it. Clients find the
cluster through ``SLURM_CONF`` (see :meth:`env`).

Inside a job, the SLURM executor plugin starts each rule with ``srun`` and strips every
``SLURM_*`` variable, ``SLURM_CONF`` included, from that srun's environment: a real cluster
has its slurm.conf where srun looks by default (``/etc/slurm``). This cluster's slurm.conf
stays in its temporary folder, so :meth:`env` puts a ``bin/srun`` first on ``PATH`` that
sets ``SLURM_CONF`` and runs the real srun.

Ports are picked free at start, so two clusters on one host do not collide. The daemons
run in the foreground as children of the test process; :meth:`stop` ends each one by its
process id (and is called even when starting fails half-way).
"""

from __future__ import annotations

import ctypes
import os
import re
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

PARTITION = "aedmp"
PROGRAMS = (
    "munged",
    "mungekey",
    "slurmctld",
    "slurmd",
    "sbatch",
    "srun",
    "squeue",
    "scancel",
    "sinfo",
)

# Fast scheduling for a test cluster: start a job as soon as it is submitted or a CPU frees,
# and no minimum gap between scheduling passes.
SCHEDULER = """\
SchedulerType=sched/builtin
SchedulerParameters=sched_interval=1,sched_min_interval=0,batch_sched_delay=0
"""


def missing_programs() -> list[str]:
    """The SLURM/munge programs this host lacks (empty: a cluster can be started)."""
    return [name for name in PROGRAMS if shutil.which(name) is None]


def _die_with_parent() -> None:
    """In the child before exec: get SIGTERM when the test process dies, however it dies
    (a killed pytest runs no finalizer), so no daemon outlives the test session."""
    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _node_line() -> str:
    """This host as slurmd sees it (real CPUs, sockets, cores and ``RealMemory`` in MB)."""
    out = subprocess.run(["slurmd", "-C"], capture_output=True, text=True, check=True).stdout
    line = out.splitlines()[0]
    if not re.search(r"\bRealMemory=[1-9][0-9]*\b", line):
        raise RuntimeError(f"slurmd -C reports no RealMemory (needed for CR_Core_Memory): {line}")
    return line


class SlurmCluster:
    def __init__(self, root: Path) -> None:
        self.root = root
        self.conf = root / "slurm.conf"
        self.munge_socket = root / "munge" / "munge.socket"
        self.bin = root / "bin"
        self._procs: dict[str, subprocess.Popen] = {}

    def env(self, path: str | None = None) -> dict[str, str]:
        """Environment for SLURM clients (sbatch, squeue, ...) of this cluster; ``path`` is
        the PATH to put the srun wrapper in front of (default: this process's PATH)."""
        path = os.environ.get("PATH", "") if path is None else path
        return {"SLURM_CONF": str(self.conf), "PATH": f"{self.bin}{os.pathsep}{path}"}

    def write_config(self) -> None:
        host = socket.gethostname()
        state, spool = self.root / "state", self.root / "spool"
        for d in (state, spool, self.munge_socket.parent, self.bin):
            d.mkdir(parents=True, exist_ok=True)
        srun = self.bin / "srun"
        srun.write_text(f'#!/bin/sh\nSLURM_CONF={self.conf} exec {shutil.which("srun")} "$@"\n')
        srun.chmod(0o755)
        self.conf.write_text(
            f"""\
ClusterName=aedmptest
SlurmctldHost={host}
SlurmctldPort={_free_port()}
SlurmdPort={_free_port()}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.munge_socket}
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
MpiDefault=none
SwitchType=switch/none
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
MinJobAge=300
ReturnToService=2
StateSaveLocation={state}
SlurmdSpoolDir={spool}
SlurmctldPidFile={self.root / "slurmctld.pid"}
SlurmdPidFile={self.root / "slurmd.pid"}
SlurmctldLogFile={self.root / "slurmctld.log"}
SlurmdLogFile={self.root / "slurmd.log"}
{SCHEDULER}{_node_line()} State=UNKNOWN
PartitionName={PARTITION} Nodes=ALL Default=YES MaxTime=INFINITE State=UP
"""
        )

    def _spawn(self, name: str, argv: list[str]) -> None:
        log = open(self.root / f"{name}.out", "wb")  # noqa: SIM115 (closed with the process)
        env = {**os.environ, **self.env()}
        self._procs[name] = subprocess.Popen(
            argv,
            stdout=log,
            stderr=subprocess.STDOUT,
            env=env,
            start_new_session=True,
            preexec_fn=_die_with_parent,
        )
        log.close()

    def start(self, timeout: float = 60) -> None:
        self.write_config()
        key = self.root / "munge" / "munge.key"
        subprocess.run(["mungekey", "--create", f"--keyfile={key}"], check=True)
        munge = self.munge_socket.parent
        self._spawn(
            "munged",
            [
                "munged",
                "--foreground",
                "--force",
                f"--socket={self.munge_socket}",
                f"--key-file={key}",
                f"--pid-file={munge / 'munged.pid'}",
                f"--log-file={munge / 'munged.log'}",
                f"--seed-file={munge / 'munged.seed'}",
            ],
        )
        self._wait(lambda: self.munge_socket.exists(), "munged socket", timeout)
        self._spawn("slurmctld", ["slurmctld", "-D", "-f", str(self.conf)])
        self._spawn("slurmd", ["slurmd", "-D", "-f", str(self.conf)])
        self._wait(self._node_idle, "the node to be idle", timeout)

    def _node_idle(self) -> bool:
        proc = self.run("sinfo", "-h", "-p", PARTITION, "-o", "%t", check=False)
        return proc.returncode == 0 and proc.stdout.strip() == "idle"

    def _wait(self, ready, what: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            for name, proc in self._procs.items():
                if proc.poll() is not None:
                    raise RuntimeError(
                        f"{name} exited ({proc.returncode}) while waiting for {what}:\n"
                        + self.logs()
                    )
            if ready():
                return
            time.sleep(0.2)
        raise RuntimeError(f"timed out after {timeout}s waiting for {what}:\n" + self.logs())

    def run(self, *argv: str, check: bool = True) -> subprocess.CompletedProcess:
        """Run a SLURM client command against this cluster."""
        return subprocess.run(
            argv,
            env={**os.environ, **self.env()},
            capture_output=True,
            text=True,
            timeout=30,
            check=check,
        )

    def exit_statuses(self) -> dict[str, int]:
        """``{job id: exit status}`` of every job that ended by itself (not cancelled), from
        the controller's log (``_job_complete: JobId=N WEXITSTATUS S``): squeue forgets a
        job MinJobAge seconds after it ends."""
        log = (self.root / "slurmctld.log").read_text()
        return {
            jobid: int(status)
            for jobid, status in re.findall(r"_job_complete: JobId=(\d+) WEXITSTATUS (\d+)", log)
        }

    def logs(self) -> str:
        parts = []
        for name in ("slurmctld.log", "slurmd.log", "munge/munged.log", "slurmctld.out"):
            path = self.root / name
            if path.exists():
                parts.append(
                    f"--- {name} (tail)\n" + "\n".join(path.read_text().splitlines()[-20:])
                )
        return "\n".join(parts)

    def stop(self) -> None:
        """Cancel this cluster's jobs, then stop the daemons this object started (slurmd
        first, munged last), each by its process id."""
        if self._procs.get("slurmctld") and self._procs["slurmctld"].poll() is None:
            self.run("scancel", f"--partition={PARTITION}", check=False)
            deadline = time.monotonic() + 30
            while (
                time.monotonic() < deadline
                and self.run("squeue", "-h", "-t", "running,completing", check=False).stdout.strip()
            ):
                time.sleep(0.5)
        for name in ("slurmd", "slurmctld", "munged"):
            proc = self._procs.pop(name, None)
            if proc is None or proc.poll() is not None:
                continue
            proc.terminate()
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=30)
