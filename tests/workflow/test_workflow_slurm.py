"""The SLURM profile against a REAL single-node SLURM on localhost.

The fixture starts munged (as user munge), slurmctld and slurmd (as root) with a one-node slurm.conf
(2 CPUs, select/cons_tres, MinJobAge=600, no accounting database) and stops them at the end. Snakemake
then runs the tiny study with ``--workflow-profile workflow/profiles/slurm --slurm-status-command squeue``:
every job goes through sbatch. A second test stops a running dust job with ``scancel --signal=TERM`` (what
SLURM sends at a time limit or a preemption): the job writes its restart file and fails with exit code 75,
the profile's retry resumes it, and the final state is that of an uninterrupted run. The tests need root
and the Debian packages slurm-wlm and munge (`.ci/run` installs them); without them they are skipped with
the reason. SLURM's client tools only read /etc/slurm/slurm.conf inside jobs (the executor drops SLURM_*
variables such as SLURM_CONF), so the test writes that file, marked as its own, and removes it afterwards;
it never replaces a slurm.conf it did not write.
"""

from __future__ import annotations

import os
import pwd
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest
from test_workflow_resume import (
    SIGTERM_DT_MAX,
    SIGTERM_RUN,
    TARGET,
    _kill_tree,
    _state,
    reference_state,
    wait_into_interval,
)
from workflow_helpers import REPO, TINY, job_counts, run_snakemake, snakemake_cmd

CONF = Path("/etc/slurm/slurm.conf")
MARKER = "# written by dustsph tests/workflow/test_workflow_slurm.py"
# the tiny study with shorter runs for the profile test (relax and dust a single output step each)
SHORT_RUNS = """
relax:
  duration: 100yr
  dt_out: 100yr
dust:
  duration: 100yr
  dt_out: 100yr
"""
BINARIES = ("munged", "munge", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo", "scancel", "scontrol")


def _missing() -> str | None:
    if os.geteuid() != 0:
        return "the real-SLURM test starts slurmctld/slurmd and must run as root"
    miss = [b for b in BINARIES if not (shutil.which(b) or Path("/usr/sbin", b).exists())]
    if miss:
        return (
            f"SLURM/munge not installed (missing {', '.join(miss)}); install the Debian packages "
            "slurm-wlm and munge (.ci/run does) to run the real-SLURM test"
        )
    try:
        pwd.getpwnam("munge")
    except KeyError:
        return "no 'munge' user (package munge not installed properly)"
    if CONF.exists() and MARKER not in CONF.read_text():
        msg = f"{CONF} exists and is not ours: not touching a real SLURM installation"
        if os.environ.get("CI") == "true":  # in CI the packages are installed: the test is required there
            pytest.fail(msg)
        return msg
    try:
        import snakemake_executor_plugin_slurm  # noqa: F401
    except ImportError:
        return "snakemake-executor-plugin-slurm not installed (pip install -e '.[slurm]')"
    return None


def _bin(name: str) -> str:
    return shutil.which(name) or str(Path("/usr/sbin", name))


def _munge_works() -> bool:
    try:
        enc = subprocess.run([_bin("munge"), "-n"], capture_output=True, timeout=10)
        if enc.returncode:
            return False
        dec = subprocess.run([_bin("unmunge")], input=enc.stdout, capture_output=True, timeout=10)
        return dec.returncode == 0
    except (OSError, subprocess.SubprocessError):
        return False


def _wait(pred, timeout, what):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if pred():
            return
        time.sleep(0.5)
    raise RuntimeError(f"timed out waiting for {what}")


def _kill_pidfile(pidfile: Path) -> None:
    try:
        pid = int(pidfile.read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return
    try:
        os.kill(pid, signal.SIGTERM)
    except ProcessLookupError:
        return
    for _ in range(40):
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return
        time.sleep(0.25)
    try:
        os.kill(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass


@pytest.fixture(scope="module")
def slurm_cluster(tmp_path_factory):
    reason = _missing()
    if reason:
        pytest.skip(reason)
    base = tmp_path_factory.mktemp("slurm")
    for sub in ("state", "spool", "log"):
        (base / sub).mkdir()
    host = socket.gethostname().split(".")[0]
    mem_mb = int(Path("/proc/meminfo").read_text().split()[1]) // 1024
    node_mem = max(1000, min(8000, int(0.5 * mem_mb)))
    CONF.parent.mkdir(parents=True, exist_ok=True)
    CONF.write_text(f"""{MARKER}
ClusterName=dustsph-test
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
CredType=cred/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
SchedulerType=sched/backfill
MinJobAge=600
ReturnToService=2
MpiDefault=none
SlurmUser=root
SlurmdUser=root
StateSaveLocation={base}/state
SlurmdSpoolDir={base}/spool
SlurmctldPidFile={base}/slurmctld.pid
SlurmdPidFile={base}/slurmd.pid
SlurmctldLogFile={base}/log/slurmctld.log
SlurmdLogFile={base}/log/slurmd.log
NodeName={host} NodeAddr=127.0.0.1 CPUs=2 RealMemory={node_mem} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
""")
    started_munge = False
    try:
        if not _munge_works():
            run_dir = Path("/run/munge")
            run_dir.mkdir(parents=True, exist_ok=True)
            shutil.chown(run_dir, "munge", "munge")
            run_dir.chmod(0o755)
            subprocess.run(["runuser", "-u", "munge", "--", _bin("munged")], check=True, timeout=30)
            started_munge = True
            _wait(_munge_works, 20, "munged")
        subprocess.run([_bin("slurmctld"), "-f", str(CONF)], check=True, timeout=30)
        subprocess.run([_bin("slurmd"), "-f", str(CONF)], check=True, timeout=30)

        def idle():
            r = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, timeout=10)
            return r.returncode == 0 and r.stdout.strip().rstrip("*") == "idle"

        _wait(idle, 60, "the SLURM node to become idle")
        yield {"partition": "debug", "base": base}
    finally:
        subprocess.run(["scancel", "--full", "--quiet", "-p", "debug"], capture_output=True, timeout=30)
        _kill_pidfile(base / "slurmd.pid")
        _kill_pidfile(base / "slurmctld.pid")
        if started_munge:
            _kill_pidfile(Path("/run/munge/munged.pid"))
        if CONF.exists() and MARKER in CONF.read_text():
            CONF.unlink()


def test_slurm_profile_runs_the_tiny_study(slurm_cluster, workdir):
    """Every job of the tiny study goes through sbatch (status from squeue, no accounting database). The
    runs are shortened (the plumbing is under test, not the physics): the executor's status checks back off
    by 10 s each time no job has finished, so every long job costs far more than its run here."""
    short = workdir / "short.yaml"
    short.write_text(SHORT_RUNS)
    proc = run_snakemake(
        workdir,
        "--workflow-profile",
        REPO / "workflow" / "profiles" / "slurm",
        "--configfile",
        TINY,
        short,
        "--slurm-status-command",
        "squeue",
        "--slurm-init-seconds-before-status-checks",
        "2",
        "--slurm-no-account",
        "--default-resources",
        f"slurm_partition={slurm_cluster['partition']}",
        "mem_mb=1000",
        "runtime=10",
        "--jobs",
        "2",
        "--latency-wait",
        "10",
        "--retries",
        "0",
        check=False,
        timeout=900,
    )
    if proc.returncode != 0:
        logs = "\n".join(
            f"== {p}\n{p.read_text()[-3000:]}" for p in sorted(workdir.glob(".snakemake/slurm_logs/**/*.log"))
        )
        raise AssertionError(f"SLURM run failed:\n{proc.stdout[-6000:]}\n{logs}")
    out = proc.stdout
    assert job_counts(out) == {
        "setup_gas": 1,
        "relax_gas": 1,
        "add_dust": 2,
        "evolve_dust": 2,
        "reduce_dust": 2,
        "plot_figures": 1,
        "summarise_run": 2,
        "summarise_runs": 1,
        "write_config": 1,
        "all": 1,
    }
    submitted = out.count("has been submitted with SLURM jobid")
    assert submitted == 12, out[-4000:]  # all but the local rules all and write_config
    assert (workdir / "results" / "figures" / "fig6_vz_contours.png").is_file()
    for size in ("100um", "1mm"):
        assert (workdir / "results" / "reduce" / f"{size}.nc").is_file()
        assert size in (workdir / "results" / "summary" / "run_summary.txt").read_text()
    # the simulation jobs ran inside SLURM allocations with their threads
    log = (workdir / "results" / "dust" / "1mm" / "evolve_dust.log").read_text()
    assert "threads=1" in log


def _running_job(rule: str) -> str | None:
    """The SLURM id of the running job of ``rule`` (the executor's comment 'rule_NAME...'), or None."""
    r = subprocess.run(["squeue", "-h", "-o", "%i|%k|%T"], capture_output=True, text=True, timeout=30)
    for line in r.stdout.splitlines():
        jobid, comment, state = (line.split("|") + ["", ""])[:3]
        if comment.startswith(f"rule_{rule}") and state == "RUNNING":
            return jobid
    return None


def test_slurm_sigterm_and_retry_resume(slurm_cluster, workdir):
    """`scancel --signal=TERM` to the running dust job: dustsph stops at the end of its step, writes
    checkpoint.h5 and exits with 75 (the job FAILED); the SLURM profile's retry resumes from the checkpoint
    and the published final state is bitwise that of an uninterrupted run."""
    cfg = workdir / "term.yaml"
    cfg.write_text(SIGTERM_RUN)
    run_snakemake(workdir, "results/dust/1mm/ic.h5", "--cores", "1", "--configfile", TINY, cfg)  # locally
    cmd = snakemake_cmd(
        TARGET,
        "--workflow-profile",
        REPO / "workflow" / "profiles" / "slurm",
        "--configfile",
        TINY,
        cfg,
        "--slurm-status-command",
        "squeue",
        "--slurm-init-seconds-before-status-checks",
        "2",
        "--slurm-no-account",
        "--default-resources",
        f"slurm_partition={slurm_cluster['partition']}",
        "mem_mb=1000",
        "runtime=10",
        "--jobs",
        "1",
        "--latency-wait",
        "10",
        "--retries",
        "1",
    )
    proc = subprocess.Popen(
        cmd, cwd=workdir, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, start_new_session=True
    )
    try:
        deadline = time.time() + 600
        jobid = None
        while time.time() < deadline and proc.poll() is None:
            jobid = jobid or _running_job("evolve_dust")
            snaps = sorted((workdir / "results" / "runs" / "dust").glob("1mm-*/snap_*.h5"))
            if jobid and len(snaps) >= 2:
                break
            time.sleep(0.05)
        assert jobid and proc.poll() is None, "the dust job ended before it could be signalled"
        wait_into_interval(snaps)
        subprocess.run(["scancel", "--signal=TERM", jobid], check=True, timeout=30)
        out = proc.communicate(timeout=900)[0]
    finally:
        _kill_tree(proc.pid)
    if proc.returncode != 0:
        logs = "\n".join(
            f"== {p}\n{p.read_text()[-3000:]}" for p in sorted(workdir.glob(".snakemake/slurm_logs/**/*.log"))
        )
        raise AssertionError(f"SLURM run failed:\n{out[-6000:]}\n{logs}")
    first = subprocess.run(["scontrol", "show", "job", jobid], capture_output=True, text=True, timeout=30)
    assert "JobState=FAILED" in first.stdout, first.stdout  # the batch script's code: the jobstep's 1
    assert out.count("has been submitted with SLURM jobid") == 2  # the stopped job and its retry
    rundir = snaps[0].parent
    runlog = (rundir / "run.log").read_text()
    assert "SIGTERM: stopped at t=" in runlog and "restart in checkpoint.h5" in runlog, runlog[-3000:]
    assert "resuming from checkpoint.h5" in runlog
    ref = reference_state(
        workdir, "results/dust/1mm/ic.h5", "1000yr", "250yr", "--set", f"dt_max={SIGTERM_DT_MAX}"
    )
    a = _state(workdir / TARGET)
    assert a.keys() == ref.keys()
    for k in a:
        np.testing.assert_array_equal(a[k], ref[k], err_msg=k)
