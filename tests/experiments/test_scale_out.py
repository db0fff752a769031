"""Sweeps that scale out: the same rows on 1 and 4 devices, on 1 and 2 processes,
after a process is killed and the run resumed, and within a memory budget; processes
whose partners never come, or that disagree on their count, exit 2 in one line."""

from __future__ import annotations

import contextlib
import os
import re
import signal
import socket
import subprocess
import sys
import time

import pandas as pd
import pytest

from jaxnav import cli, memory
from jaxnav.experiments import hosts, study, sweep
from tests.experiments.rooms import toml_room

STUDY = """
[study]
chunk = 4
[suite]
scenarios = ["room.toml"]
[[planners]]
kind = "traditional"
[[planners]]
kind = "improved"
[weights]
smooth = [0.0, 0.2, 0.4]
"""


def _write_study(folder, chunk=4, smooth=(0.0, 0.2, 0.4), max_time=5.0):
    folder.mkdir(parents=True, exist_ok=True)
    room = toml_room().replace("max_time = 30.0", f"max_time = {max_time}")
    (folder / "room.toml").write_text(room, encoding="utf-8")
    text = STUDY.replace("chunk = 4", f"chunk = {chunk}")
    text = text.replace("[0.0, 0.2, 0.4]", "[" + ", ".join(map(str, smooth)) + "]")
    (folder / "s.toml").write_text(text, encoding="utf-8")
    return folder / "s.toml"


def _env(devices: int, **extra) -> dict:
    cluster = {v for _, names in hosts.CLUSTER_ENVS for v in names}
    # the suite's cap on XLA:CPU's vector instructions (tests/conftest.py) goes
    # with the device count: under AVX-512, 1 and 4 devices differ in last bits
    isa = [f for f in os.environ.get("XLA_FLAGS", "").split()
           if f.startswith("--xla_cpu_max_isa")]  # fmt: skip
    return {
        **{k: v for k, v in os.environ.items() if k not in cluster},  # none found
        "XLA_FLAGS": " ".join([f"--xla_force_host_platform_device_count={devices}",
                               *isa]),  # fmt: skip
        cli.NO_CACHE_ENV: "1",
        **extra,
    }


def _sweep(folder, out, devices, *args, env=None, stderr=subprocess.STDOUT):
    cmd = [sys.executable, "-m", "jaxnav.cli", "sweep", "s.toml", "--out", out,
           "--no-progress", *args]  # fmt: skip
    return subprocess.Popen(cmd, cwd=folder, env=env or _env(devices),
                            stdout=subprocess.PIPE, stderr=stderr,
                            text=True)  # fmt: skip


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _team(folder, out, port, devices=2, env_extra=None):
    """Two processes of one run on 127.0.0.1, ``devices`` CPU devices each."""
    env = _env(devices, **(env_extra or {}))
    return [
        _sweep(folder, out, devices, "--coordinator", f"127.0.0.1:{port}",
               "--num-processes", "2", "--process-id", str(i), env=env)
        for i in range(2)
    ]  # fmt: skip


def _finish(runs, timeout=600):
    outs = [r.communicate(timeout=timeout)[0] for r in runs]
    assert [r.returncode for r in runs] == [0] * len(runs), outs
    return outs


def _single(folder):
    """The study's table from this process on one device (paths relative to the
    study's folder, as in the subprocesses)."""
    with contextlib.chdir(folder):
        st = study.load_study("s.toml")
        return sweep.run_study(st, "one", progress=False).table


@pytest.fixture(scope="module")
def one_device(tmp_path_factory):
    folder = tmp_path_factory.mktemp("scale")
    _write_study(folder)
    return folder, _single(folder)


@pytest.mark.slow  # ~45 s with the one-device sweep it compares with
def test_four_devices_give_the_rows_of_one_bit_for_bit(one_device):
    folder, table = one_device
    (out,) = _finish([_sweep(folder, "four", 4)])
    assert "on 4 devices" in out
    # 6 missions in chunks of 4: the second chunk has 2 (padded for 4 devices)
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "four/results.parquet"),
                                  table, check_exact=True)  # fmt: skip


@pytest.mark.slow  # ~40 s: two sweep processes, each compiling
def test_two_processes_give_the_table_of_one(one_device):
    folder, table = one_device
    outs = _finish(_team(folder, "two", _free_port()))
    assert "process 0 of 2" in outs[0] and "process 1 of 2" in outs[1]
    pd.testing.assert_frame_equal(pd.read_parquet(folder / "two/results.parquet"),
                                  table, check_exact=True)  # fmt: skip
    names = sorted(p.name for p in (folder / "two/parts").iterdir())
    assert names == ["part-00000.parquet", "part-00001.parquet"]


def test_chunks_are_shared_round_robin():
    assert hosts.share(7, 0, 3) == [0, 3, 6]
    assert hosts.share(7, 2, 3) == [2, 5]
    assert sorted(sum((hosts.share(9, i, 4) for i in range(4)), [])) == list(range(9))


@pytest.mark.slow
def test_a_killed_process_loses_only_its_chunk_and_the_rerun_has_every_row_once(
    tmp_path,
):
    # 12 chunks of 2 missions of up to 300 steps: a process's chunks take turns on
    # its two pools, so when its first part is saved most of its chunks are left.
    # The reference is the same team uninterrupted (at 2 lanes a device, 1 and 2
    # devices differ in min_clearance's last bits, before the refilled lanes too)
    _write_study(tmp_path, chunk=2, smooth=tuple(0.05 * k for k in range(12)),
                 max_time=30.0)  # fmt: skip
    _finish(_team(tmp_path, "ref", _free_port()))
    single = pd.read_parquet(tmp_path / "ref/results.parquet")
    parts = tmp_path / "two" / "parts"
    runs = _team(tmp_path, "two", _free_port(), env_extra={
        hosts.HEARTBEAT_ENV: "5"})  # fmt: skip
    deadline = time.monotonic() + 300
    while not (parts / "part-00001.parquet").is_file():  # process 1's first chunk
        assert time.monotonic() < deadline and runs[1].poll() is None
        time.sleep(0.05)
    runs[1].send_signal(signal.SIGKILL)
    runs[1].communicate()
    runs[0].communicate(timeout=300)  # stopped by JAX's coordination service
    assert runs[0].returncode != 0 and not (tmp_path / "two/results.parquet").exists()
    done = sorted(p.name for p in parts.glob("part-*.parquet"))
    assert "part-00001.parquet" in done and len(done) < 12
    outs = _finish(_team(tmp_path, "two", _free_port()))
    resumed = sum(int(re.search(r"\((\d+) resumed\)", o).group(1)) for o in outs)
    assert resumed == len(done)
    table = pd.read_parquet(tmp_path / "two/results.parquet")
    assert table["mission"].tolist() == list(range(24))  # every row exactly once
    pd.testing.assert_frame_equal(table, single, check_exact=True)


@pytest.mark.slow  # ~25 s: sweep processes whose peak memory is measured
def test_the_memory_budget_sizes_the_chunk_and_bounds_the_peak(tmp_path):
    path = _write_study(tmp_path, chunk=64)
    st = study.load_study(path)
    per_mission = memory.peak_bytes(sweep.memory_needs(st, chunk=3)) - (
        memory.peak_bytes(sweep.memory_needs(st, chunk=2))
    )
    assert per_mission > 0
    budget = memory.peak_bytes(sweep.memory_needs(st, chunk=3)) + per_mission // 2
    assert sweep.fit_chunk(st, budget=budget) == 3  # fewer than the 6 missions
    # the child's own peak RSS: VmHWM of its image after exec (its ru_maxrss
    # would start at this test process's peak, which the kernel carries over exec)
    code = (
        "import sys; from jaxnav.cli import main; rc = main(sys.argv[1:]); "
        "print([l for l in open('/proc/self/status') if l.startswith('VmHWM')][0]); "
        "sys.exit(rc)"
    )
    argv = ["sweep", "s.toml", "--out", "out", "--no-progress", "--memory-budget",
            str(budget)]  # fmt: skip
    run = subprocess.run([sys.executable, "-c", code, *argv], cwd=tmp_path, env=_env(1),
                         capture_output=True, text=True, timeout=600)  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    assert "6 missions in 2 chunks" in run.stdout and "chunk: 3 missions" in run.stdout
    peak_kib = int(re.search(r"VmHWM:\s+(\d+) kB", run.stdout).group(1))
    assert peak_kib * 1024 <= budget


def test_a_run_that_cannot_fit_one_mission_is_refused_before_it_starts(tmp_path):
    path = _write_study(tmp_path)
    st = study.load_study(path)
    one = memory.peak_bytes(sweep.memory_needs(st, chunk=1))
    with pytest.raises(memory.MemoryBudgetError) as err:
        sweep.fit_chunk(st, budget=one - 1)
    assert "not even one mission per chunk fits" in str(err.value)
    run = _sweep(tmp_path, "out", 1, "--memory-budget", str(one - 1))
    out = run.communicate(timeout=300)[0].strip().splitlines()
    assert run.returncode == 2 and len(out) == 1, out
    assert out[0].startswith("jaxnav: error: s.toml: ") and "one mission" in out[0]
    assert not (tmp_path / "out").exists()


_BIG_CHILD = """
import jax, numpy as np, pandas as pd
from jaxnav.batch import local_mesh
from jaxnav.experiments import study, sweep
st = study.parse_study({"study": {"chunk": 1024, "max_steps": 600},
                        "suite": {"random": {"n": 100, "seed": 0}},
                        "planners": [{"name": "improved", "kind": "improved"}],
                        "weights": {"heading": [0.1 * k for k in range(1, 11)]}}, "x")
cases = sweep.study_cases(st)
rows, specs, cmaps, cfgs, options, _ = sweep.missions(st, cases)
shape = tuple(max(c.field.shape[i] for c in cmaps) for i in (0, 1))
run = [pd.DataFrame(sweep.run_chunk(rows, specs, cmaps, shape, cfgs[0], 1024,
                                    cases, options, local_mesh(jax.devices()[:d])))
       for d in (1, 2)]
num = run[0].select_dtypes("number").columns
same = (run[0][num] == run[1][num]) | (run[0][num].isna() & run[1][num].isna())
print("differing rows:", int((~same.all(axis=1)).sum()), "of", len(run[0]))
"""


@pytest.mark.slow  # 1,000 missions of up to 600 steps, twice
@pytest.mark.parametrize("exact", ["0", "1"])
def test_a_thousand_missions_give_one_and_two_devices_the_same_rows_bit_for_bit(
    exact,
):
    # without blocks (one call split over the devices) 2-4 of these 1,000 rows
    # differed in their last bits between 1 and 2 devices: fast math orders float
    # operations by the per-device shape. JAXNAV_EXACT=1 turns fast math off.
    run = subprocess.run([sys.executable, "-c", _BIG_CHILD], capture_output=True,
                         text=True, timeout=1200,
                         env=_env(2, JAXNAV_EXACT=exact))  # fmt: skip
    assert run.returncode == 0, run.stderr[-2000:]
    assert "differing rows: 0 of 1000" in run.stdout, run.stdout


def _process(folder, port, n, i, timeout_s):
    """Process ``i`` of ``n`` of a run on 127.0.0.1 (stderr kept apart)."""
    return _sweep(folder, "out", 1, "--coordinator", f"127.0.0.1:{port}",
                  "--num-processes", str(n), "--process-id", str(i),
                  "--init-timeout", str(timeout_s), stderr=subprocess.PIPE)  # fmt: skip


def _refused(run, timeout=300) -> tuple[str, list[str]]:
    """The one error line of a process that exited 2, and its stderr lines (JAX's
    own, such as Gloo's, may come among them; no traceback, no C++ abort)."""
    out, err = run.communicate(timeout=timeout)  # a safety net, not a measure
    errors = [line for line in err.splitlines() if line.startswith("jaxnav: error:")]
    assert run.returncode == 2 and len(errors) == 1, (out, err)
    assert "Traceback" not in err and "Check failure" not in err, err
    assert "missions in" not in out  # no sweep ran
    return errors[0], err.splitlines()


@pytest.mark.parametrize("pid", [1, 0])
def test_a_process_whose_partner_never_comes_says_so_and_exits_2(tmp_path, pid):
    """Process 1 with no coordinator listening on the port; process 0 with no
    process 1."""
    _write_study(tmp_path)
    port = _free_port()  # nothing listens there
    line, err = _refused(_process(tmp_path, port, 2, pid, 3))
    where = f"127.0.0.1:{port}"
    joining = f"jaxnav: process {pid} of 2: joining the coordinator at {where} "
    assert err[0] == joining + "(timeout 3 s)"  # said before it waits
    assert line.startswith(f"jaxnav: error: process {pid} of 2: ")
    assert where in line and "within 3 s (--init-timeout)" in line
    assert "--num-processes 2" in line and "firewall" in line
    assert ("process 0 is running and reachable" in line) == (pid == 1)
    assert not (tmp_path / "out").exists()  # no part, claim or lock left behind


@pytest.mark.parametrize(
    ("counts", "expect"),
    [
        ((2, 3), "runs 2 processes, started with --num-processes 2 and 3: give "
                 "every process the same --num-processes"),
        ((3, 2), "within 5 s (--init-timeout)"),
    ],
)  # fmt: skip
def test_processes_started_with_different_counts_exit_2_in_one_line(
    tmp_path, counts, expect
):
    """Process 1 asks for more processes than process 0 (JAX lets it join the
    smaller run: jaxnav refuses once joined), or for fewer (no run starts)."""
    _write_study(tmp_path)
    port = _free_port()
    timeout_s = 60 if counts == (2, 3) else 5
    runs = [_process(tmp_path, port, n, i, timeout_s) for i, n in enumerate(counts)]
    for i, run in enumerate(runs):
        line, _ = _refused(run)
        assert line.startswith(f"jaxnav: error: process {i} of {counts[i]}: ")
        assert f"127.0.0.1:{port}" in line and expect in line, line
    assert not (tmp_path / "out").exists()


def test_distributed_outside_a_cluster_names_what_it_looked_for(
    tmp_path, monkeypatch, capsys
):
    for _, names in hosts.CLUSTER_ENVS:
        for name in names:
            monkeypatch.delenv(name, raising=False)
    for name in (hosts.COORDINATOR_ENV, hosts.NUM_PROCESSES_ENV, hosts.PROCESS_ID_ENV):
        monkeypatch.delenv(name, raising=False)
    path = _write_study(tmp_path)
    out = tmp_path / "out"
    for flags, what in [
        (["--distributed"], "--distributed: "),
        (["--num-processes", "2"], "--num-processes without --coordinator and "
                                   "--process-id: "),
    ]:  # fmt: skip
        assert cli.main(["sweep", str(path), "--out", str(out), *flags]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and err[0].startswith(f"jaxnav: error: {what}"), err
        line = err[0]
        assert "no cluster environment found" in line
        for env in ("Slurm ($SLURM_JOB_ID", "Open MPI ($OMPI_MCA_orte_hnp_uri)",
                    "Kubernetes ($KUBERNETES_SERVICE_HOST)"):  # fmt: skip
            assert env in line
        assert "--coordinator HOST:PORT --num-processes N --process-id I" in line
        assert "$JAX_COORDINATOR_ADDRESS, $JAXNAV_NUM_PROCESSES and " in line
    assert not out.exists()
