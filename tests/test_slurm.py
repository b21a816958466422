"""deploy/slurm for real: a one-node Slurm cluster (Debian's slurm-wlm and munge, started here
in a temporary folder with its own ports) runs the build's array and its merge job, and a
task killed mid-scene resumes when requeued. Skipped, with the reason, where Slurm is not
installed or this is not root (``make test`` installs it as root where apt-get works)."""

import json
import os
import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("bpy")
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
SUBMIT = ROOT / "deploy" / "slurm" / "submit.sh"
DATAGEN = str(Path(sys.executable).with_name("datagen"))
TINY = ["--resolution", "48", "--views", "2", "--photos-per-view", "1", "--samples", "4"]
TOOLS = ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "scontrol", "sinfo")
# The node's resources for a task: the test machine has 2 cores.
TASK_SIZE = "--cpus-per-task=1 --mem=2G"


def _unavailable() -> str | None:
    missing = [tool for tool in TOOLS if shutil.which(tool) is None]
    if missing:
        return f"Slurm is not installed ({', '.join(missing)} missing; apt-get install slurm-wlm munge)"
    if os.geteuid() != 0:
        return "a one-node Slurm cluster needs root to start slurmd"
    return None


def _free_ports(count: int) -> list[int]:
    sockets = [socket.socket() for _ in range(count)]
    for s in sockets:
        s.bind(("127.0.0.1", 0))
    ports = [s.getsockname()[1] for s in sockets]
    for s in sockets:
        s.close()
    return ports


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """The environment of a running one-node cluster (SLURM_CONF set)."""
    reason = _unavailable()
    if reason:
        pytest.skip(reason)
    home = tmp_path_factory.mktemp("slurm")
    for name in ("state", "spool", "munge"):
        (home / name).mkdir()
    (home / "munge").chmod(0o700)
    key = home / "munge" / "munge.key"
    key.write_bytes(os.urandom(1024))
    key.chmod(0o600)
    munge_socket = home / "munge" / "munge.socket"
    subprocess.run(["munged", "--force", f"--socket={munge_socket}", f"--key-file={key}",
                    f"--pid-file={home / 'munge' / 'munged.pid'}", f"--log-file={home / 'munge' / 'munged.log'}",
                    f"--seed-file={home / 'munge' / 'seed'}"], check=True)
    host = socket.gethostname().split(".")[0]
    controller, node = _free_ports(2)
    conf = home / "slurm.conf"
    conf.write_text(f"""ClusterName=p2rtest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={controller}
SlurmdPort={node}
AuthType=auth/munge
AuthInfo=socket={munge_socket}
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
MpiDefault=none
ReturnToService=2
StateSaveLocation={home / 'state'}
SlurmdSpoolDir={home / 'spool'}
SlurmctldPidFile={home / 'slurmctld.pid'}
SlurmdPidFile={home / 'slurmd.pid'}
SlurmctldLogFile={home / 'slurmctld.log'}
SlurmdLogFile={home / 'slurmd.log'}
NodeName={host} NodeAddr=127.0.0.1 CPUs=2 RealMemory=4000 State=UNKNOWN
PartitionName=test Nodes={host} Default=YES MaxTime=INFINITE State=UP
""")
    env = {**os.environ, "SLURM_CONF": str(conf)}
    try:
        subprocess.run(["slurmctld", "-i"], env=env, check=True)
        subprocess.run(["slurmd"], env=env, check=True)
        deadline = time.time() + 60
        while _run(env, "sinfo", "-h", "-o", "%t").strip() != "idle":
            if time.time() > deadline:
                pytest.fail("the one-node Slurm cluster did not come up: " + (home / "slurmd.log").read_text()[-2000:])
            time.sleep(0.5)
        yield env
    finally:
        subprocess.run(["scontrol", "shutdown"], env=env, capture_output=True)
        subprocess.run(["munged", "--stop", f"--socket={munge_socket}"], capture_output=True)


def _run(env, *command) -> str:
    return subprocess.run(command, env=env, capture_output=True, text=True, check=True).stdout


def _submit(env, out: Path, tasks: int, scenes: int = 3) -> tuple[str, str]:
    line = _run(env, str(SUBMIT), "--out", str(out), "--scenes", str(scenes), "--tasks", str(tasks),
                "--seed", "11", "--sbatch", TASK_SIZE, "--", *TINY)
    words = line.split()
    return words[2].rstrip(","), words[4]  # "build array 7, merge 8"


def _wait(env, *jobs: str, timeout: float = 600) -> None:
    deadline = time.time() + timeout
    while True:
        # squeue lists pending and running jobs; one purged after it ended is an error here.
        queued = subprocess.run(["squeue", "-h", "-j", ",".join(jobs), "-o", "%i"], env=env, capture_output=True,
                                text=True)
        if queued.returncode != 0 or not queued.stdout.strip():
            return
        assert time.time() < deadline, _run(env, "squeue")
        time.sleep(1)


@pytest.fixture(scope="module")
def single_process(tmp_path_factory):
    """The same build made by one process, and its merged manifest."""
    out = tmp_path_factory.mktemp("single")
    subprocess.run([DATAGEN, "build", "--out", str(out), "--scenes", "3", "--seed", "11", *TINY, "--quiet"],
                   check=True, capture_output=True)
    subprocess.run([DATAGEN, "verify", str(out), "--manifest", "--scenes", "3"], check=True, capture_output=True)
    return json.loads((out / "dataset-manifest.json").read_text())


def test_the_array_and_its_merge_equal_a_one_process_build(cluster, single_process, tmp_path):
    out = tmp_path / "array"
    array, merge = _submit(cluster, out, tasks=2)
    _wait(cluster, array, merge)
    manifest = json.loads((out / "dataset-manifest.json").read_text())
    assert manifest["complete"] and manifest["missing"] == [] and manifest["built"] == 3
    assert manifest["shards"] == single_process["shards"]  # same scene ids, same content checksums
    assert manifest["content_sha256"] == single_process["content_sha256"]
    # Each task built its own share and said so in its own report.
    for index, scenes in ((0, [0, 2]), (1, [1])):
        report = json.loads((out / f"datagen-build-{index}-of-2.json").read_text())
        assert report["built_scenes"] == scenes
    assert "3 of 3 shard(s) sound" in (out / f"p2r-merge-{merge}.log").read_text()


def test_a_task_killed_mid_scene_resumes_when_requeued(cluster, single_process, tmp_path):
    out = tmp_path / "requeued"
    array, merge = _submit(cluster, out, tasks=1)
    task = f"{array}_0"
    deadline = time.time() + 300
    while not (out / "scene-000000.tar").exists():
        assert time.time() < deadline, "the task never finished its first scene"
        time.sleep(0.2)
    time.sleep(0.5)  # into the second scene
    _run(cluster, "scontrol", "requeue", task)  # as a preemption does: the task is killed and queued again
    # Slurm holds a requeued job back for about two minutes; let it start at once.
    _run(cluster, "scontrol", "update", f"JobId={task}", "StartTime=now")
    _wait(cluster, array, merge)
    manifest = json.loads((out / "dataset-manifest.json").read_text())
    assert manifest["shards"] == single_process["shards"]
    assert not list(out.glob(".*partial*"))
    assert "Restarts=1" in _run(cluster, "scontrol", "show", "job", array)
    # The rerun built only what the killed run had not finished.
    events = [json.loads(line) for line in (out / "build-log.jsonl").read_text().splitlines()]
    done = [e["scene"] for e in events if e["event"] == "scene_done"]
    assert sorted(done) == [0, 1, 2] and len(done) == 3


def test_the_training_job_runs_torchrun_under_srun(cluster, tmp_path):
    from synthetic_shards import make_training_shards

    data = make_training_shards(tmp_path / "shards", scenes=6, views=8, size=32)
    run = tmp_path / "run"
    env = {**cluster, "P2R_REPO": str(ROOT), "P2R_DATA": str(data), "P2R_RUN": str(run), "P2R_PROCS_PER_NODE": "2",
           "P2R_PORT": str(_free_ports(1)[0]), "P2R_VENV": str(Path(sys.executable).parent.parent)}
    job = subprocess.run(
        ["sbatch", "--parsable", "--nodes=1", "--cpus-per-task=2", "--mem=3G", f"--chdir={tmp_path}",
         "--export=ALL", str(ROOT / "deploy" / "slurm" / "train.sbatch"),
         "--snet", "tiny", "--dnet", "tiny", "--crop", "32", "--batch-size", "4", "--workers", "1",
         "--stages", "snet-l2", "--epochs", "1", "--no-progress"],
        env=env, capture_output=True, text=True, check=True).stdout.strip()
    _wait(cluster, job)
    log = (tmp_path / f"p2r-train-{job}.log").read_text()
    weights = run / "models" / "snet-l2.safetensors"
    assert weights.exists(), log[-3000:]
    assert json.loads((run / "config.json").read_text())  # the run is resumable where it ran
