"""Faults a user's machine brings: two identical runs at once, SIGTERM to a command with workers, a
full disk.  Each command keeps what finished, loses nothing it reported, leaves no process behind,
and names what failed in one line."""
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from models.files import DATA_DIR

OD = [str(Path(sys.executable).with_name("od"))] if Path(sys.executable).with_name("od").exists() else \
    [sys.executable, "-m", "od"]
SHORT = (DATA_DIR / "jobs" / "default_simulate.toml").read_text().replace("duration_h = 24.0", "duration_h = 1.0") \
    .replace("degree = 120", "degree = 20").replace("order = 120", "order = 20")


def _descendants(pid: int) -> list:
    """The pids of the processes below ``pid`` (from /proc)."""
    children = {}
    for p in Path("/proc").iterdir():
        if p.name.isdigit():
            try:
                ppid = int((p / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(ppid, []).append(int(p.name))
    out, todo = [], [pid]
    while todo:
        for c in children.get(todo.pop(), []):
            out.append(c)
            todo.append(c)
    return out


def _alive(pid: int) -> bool:
    try:
        state = (Path("/proc") / str(pid) / "stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def test_two_identical_runs_started_together_both_finish_with_their_results(tmp_path):
    job = tmp_path / "job.toml"
    job.write_text(SHORT)
    out = tmp_path / "runs"
    procs = [subprocess.Popen([*OD, "simulate", str(job), "-o", str(out), "-q"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(2)]
    results = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], results
    folder = out / "grace-like-pair"
    assert (folder / "summary.json").exists() and (folder / "GRACE-A.oem").exists()
    assert not [p for p in out.rglob("*") if p.name.startswith(".partial") or p.name.endswith(".tmp")]


@pytest.mark.parametrize("command", ["grm", "campaign"])
def test_sigterm_to_a_command_with_workers_leaves_no_process(tmp_path, command):
    """SIGTERM once the workers run: the command exits, and none of its processes is left."""
    args = {"grm": ["grm", "--quick", "--workers", "2"],
            "campaign": ["campaign", str(DATA_DIR / "jobs" / "campaign_table1.toml"), "--quick", "--workers", "2"]}
    proc = subprocess.Popen([*OD, *args[command], "-o", str(tmp_path / "runs"), "-q"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)
    deadline, workers = time.monotonic() + 120, []
    while time.monotonic() < deadline and not workers and proc.poll() is None:
        time.sleep(0.1)
        workers = _descendants(proc.pid)              # the workers at work
    assert workers, "the command started no worker"
    os.kill(proc.pid, signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    time.sleep(1.0)
    left = [p for p in workers if _alive(p)]
    if left:                                          # clean up before failing
        os.killpg(proc.pid, signal.SIGKILL)
    assert not left, f"{command}: processes left after SIGTERM: {left}"
    assert proc.returncode != 0 and "interrupted" in err and "Traceback" not in err, err
    assert not [p for p in (tmp_path / "runs").rglob(".partial*")]


@pytest.fixture
def small_disk(tmp_path):
    """A 256 KiB file system (tmpfs; needs the right to mount, else the test is skipped)."""
    mnt = tmp_path / "disk"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=256k", "tmpfs", str(mnt)], capture_output=True)
    if r.returncode != 0:
        pytest.skip("cannot mount a small file system here")
    yield mnt
    subprocess.run(["umount", str(mnt)], capture_output=True)


def test_a_full_disk_ends_in_one_line_with_the_path_and_no_temporaries(tmp_path, small_disk):
    job = tmp_path / "job.toml"
    job.write_text(SHORT)
    r = subprocess.run([*OD, "simulate", str(job), "-o", str(small_disk), "-q"], capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and "No space left on device" in lines[0] and str(small_disk) in lines[0], r.stderr
    assert list(small_disk.iterdir()) == []                     # no partial folder, no temporary file


def test_sigint_on_a_serial_campaign_keeps_the_finished_tasks_and_says_so(tmp_path):
    proc = subprocess.Popen([*OD, "campaign", str(DATA_DIR / "jobs" / "campaign_table1.toml"), "--quick", "--serial",
                             "-o", str(tmp_path / "runs"), "-q"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)
    tasks = tmp_path / "runs" / "grace-table1-quick" / "tasks"
    deadline, done = time.monotonic() + 180, []
    while time.monotonic() < deadline and not done and proc.poll() is None:
        time.sleep(0.2)
        done = [p for p in tasks.glob("*.json") if p.name != "stage.json"] if tasks.exists() else []
    assert done, "no task finished"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err
    assert "task records that had finished are kept" in err and "no results" not in err, err
    assert all(p.exists() for p in done)                        # what finished is kept


def test_concurrent_atomic_writes_of_one_file_all_succeed(tmp_path):
    """Two writers of the same file, 60 writes each at once: every write succeeds, and the file is
    always one writer's whole text (unique temporary names in the same folder)."""
    from concurrent.futures import ThreadPoolExecutor
    from models.files import atomic_write_text
    target = tmp_path / "results.json"
    texts = {w: (f"writer {w}\n" * 2000) for w in (0, 1)}

    def write(w):
        for _ in range(60):
            atomic_write_text(target, texts[w])
            assert target.read_text() in texts.values()
    with ThreadPoolExecutor(2) as pool:
        list(pool.map(write, (0, 1)))
    assert target.read_text() in texts.values()
    assert [p.name for p in tmp_path.iterdir()] == ["results.json"]


def _where_the_worker_runs():
    from distributed import get_worker
    w = get_worker()
    return w.local_directory, w.scheduler.address


def test_the_local_dask_cluster_listens_on_localhost_and_keeps_its_scratch_in_the_run_folder(tmp_path):
    from od.apps.study import Runner
    from od.apps.study.runner import Task
    scratch = tmp_path / "run" / ".dask-scratch"
    runner = Runner(workers=1, scheduler="local", scratch=scratch)
    (local, address), = runner.run([Task("where", _where_the_worker_runs)])
    assert address.startswith("tcp://127.0.0.1:"), address
    assert Path(local).resolve().is_relative_to(scratch.resolve()), local


def test_a_worker_signalled_before_it_set_its_handlers_ends_quietly(capfd):
    """A forked process inherits the command's SIGTERM handler until its first line resets it; a
    SIGTERM in that window ends it as the default action would (exit 128 + 15), with no traceback."""
    import multiprocessing as mp
    from od.apps.study.runner import interrupts_as_keyboard
    ctx = mp.get_context("fork")
    with interrupts_as_keyboard():
        child = ctx.Process(target=time.sleep, args=(30,))          # keeps the inherited handlers
        child.start()
        time.sleep(0.5)
        os.kill(child.pid, signal.SIGTERM)
        child.join(10)
    assert child.exitcode == 128 + signal.SIGTERM, child.exitcode
    assert "Traceback" not in capfd.readouterr().err


def test_a_sigterm_during_the_fork_is_caught_after_it():
    """A SIGTERM that reaches the command while it forks a worker (here: sent from the interpreter's own
    after-fork hook, where logging releases its lock) is held back until the fork is done, then raised
    as the KeyboardInterrupt the command handles; without the hold it is printed as an ignored
    exception and lost, and the run carries on."""
    code = """
import multiprocessing as mp, os, signal, sys, time
from od.apps.study.runner import _start_unsignalled, interrupts_as_keyboard
armed = []
os.register_at_fork(after_in_parent=lambda: armed and os.kill(os.getpid(), signal.SIGTERM))
ctx = mp.get_context("fork")
with interrupts_as_keyboard():
    armed.append(1)
    child = ctx.Process(target=time.sleep, args=(0.2,), daemon=True)
    try:
        _start_unsignalled(child)
        time.sleep(1.0)
        print("lost")
    except KeyboardInterrupt as exc:
        print("caught:", exc)
    child.join(5)
"""
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         cwd=Path(__file__).resolve().parents[1])
    assert "caught: terminated (SIGTERM)" in run.stdout, (run.stdout, run.stderr)
    assert "Exception ignored" not in run.stderr and "Traceback" not in run.stderr, run.stderr
