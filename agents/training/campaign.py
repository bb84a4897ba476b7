"""The benchmark's long training runs, resumable across days: plan, run, extend, export.

    python -m agents.training.campaign headline --dry-run                 # the jobs and their state
    python -m agents.training.campaign headline --jobs 2                  # run what is left, two at a time
    python -m agents.training.campaign headline --tasks dislodging --seeds 0,1
    python -m agents.training.campaign matched --budget 2000000       # every method at one budget

The ``headline`` plan is every task's parameter-shared PPO and residual PPO, seeds 0-4, at
10M agent-steps each, with ``train.py``'s defaults (the tuned ``agents/training/hyperparams.toml``,
observation and reward normalisation, the batched envs). Each job is one ``train.py`` run
under ``runs/campaign/``, started with ``OMP_NUM_THREADS=1`` and logged beside it; a run
that was cut short (the machine stopped, the process was killed) is continued with
``train.py --resume`` from its newest checkpoint.

When a run reaches its budget, its evaluation curve is checked: where the last 20 % of the
training still improved the first main metric by more than 5 % (:func:`still_improving`), the
run is continued to twice the budget, up to 50M, and its state says so. A finished run is
exported to the zoo twice: its best checkpoint on the evaluation seeds as ``<algo>_<mode>``
and its last as ``<algo>_<mode>_final``.

The ``matched`` plan trains every other method at one agent-step budget (``--budget``,
default 2M), 5 seeds each, with the headline's tuned shared PPO at the same budget beside
them: parameter-shared PPO, RecurrentPPO and SAC through ``train.py``, MAPPO and IPPO
through ``python -m agents.training.marl`` (its frame budget is the agent-steps over the
task's agents). Its runs are never extended, since they compare at one budget, and export
as ``<algo>_<mode>_<budget>`` (e.g. ``ppo_shared_2M``, ``mappo_shared_2M``). A MARL run has
no ``--resume``: one cut short starts again.

The plan's state (``runs/campaign/<plan>.json``) records per job its status, the wall-clock
segments it trained in and the CPU-seconds of its processes (from ``os.wait4``), which the
results page adds up. While a process runs, the state also holds its segment so far and
its CPU-seconds so far (``running``, refreshed every :data:`POLL_S` seconds from
``/proc``), so a campaign that is killed outright loses at most that long of its
accounting: the next start adds the unfinished segment to the job's. A ``train.py`` run
that stopped short of its budget (a SIGTERM saves a checkpoint and exits cleanly) stays
pending and is continued on the next start, not exported. SIGTERM or Ctrl-C stops the
campaign cleanly: it passes the signal on to its trainings, which save a checkpoint, keeps
their accounting and leaves their jobs pending.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import mrenvs

from ..policies.zoo import trained_steps

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "runs" / "campaign"
HEADLINE_STEPS = 10_000_000
MATCHED_STEPS = 2_000_000
MAX_STEPS = 50_000_000
#: the signals that stop a campaign cleanly (Campaign.stop)
STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT)
#: seconds between the refreshes of a running process's segment and CPU in the state
POLL_S = 30.0
#: the algorithms trained through python -m agents.training.marl (BenchMARL)
MARL_ALGOS = ("mappo", "ippo", "masac")
#: a MARL run's wall-clock cap (minutes): far beyond its budget, so the budget ends it
MARL_MINUTES = 24 * 60
#: the matched plan's methods, (algo, mode)
MATCHED_METHODS = (("ppo", "shared"), ("recurrent_ppo", "shared"), ("sac", "shared"),
                   ("mappo", "shared"), ("ippo", "shared"))
#: the last fraction of training whose gain decides an extension, and the gain that does
LAST_FRACTION, GAIN = 0.2, 0.05


@dataclass(frozen=True)
class Job:
    task: str
    algo: str
    mode: str
    seed: int
    budget: int
    extra: tuple[str, ...] = ()  # further train.py flags of a new run
    extend: bool = True  # continued while still improving (still_improving)
    label: str = ""  # appended to the zoo method's name

    @property
    def name(self) -> str:
        return f"{self.task}_{self.algo}_{self.mode}{self.label}_s{self.seed}"

    @property
    def marl(self) -> bool:
        """Whether the job trains through ``python -m agents.training.marl``."""
        return self.algo in MARL_ALGOS


def headline_jobs(tasks: list[str], seeds: list[int], budget: int = HEADLINE_STEPS) -> list[Job]:
    return [Job(t, "ppo", mode, s, budget) for t in tasks for mode in ("shared", "residual") for s in seeds]


def budget_label(budget: int) -> str:
    """``_2M`` for 2,000,000 agent-steps, ``_500k`` for 500,000, else the number."""
    for unit, name in ((1_000_000, "M"), (1_000, "k")):
        if budget % unit == 0:
            return f"_{budget // unit}{name}"
    return f"_{budget}"


def matched_jobs(tasks: list[str], seeds: list[int], budget: int = MATCHED_STEPS) -> list[Job]:
    return [Job(t, algo, mode, s, budget, extend=False, label=budget_label(budget))
            for t in tasks for algo, mode in MATCHED_METHODS for s in seeds]


PLANS = {"headline": headline_jobs, "matched": matched_jobs}
#: each plan's budget where --budget is not given
DEFAULT_BUDGETS = {"headline": HEADLINE_STEPS, "matched": MATCHED_STEPS}


def still_improving(eval_csv: Path, task: str, total: int) -> bool:
    """Whether the last :data:`LAST_FRACTION` of the run improved the first main metric by more
    than :data:`GAIN` (relative to the best value before it), on the evaluation curve."""
    if not eval_csv.exists():
        return False
    entry = mrenvs.task_entry(task)
    key = entry.main_metrics[0]
    lower = entry.metric(key).lower_is_better
    with open(eval_csv) as f:
        rows = [(int(r["timesteps"]), float(r[key])) for r in csv.DictReader(f)
                if r.get(key) not in ("", None)]
    cut = (1 - LAST_FRACTION) * total
    before = [v for t, v in rows if t <= cut and v == v]
    after = [v for t, v in rows if t > cut and v == v]
    if not before or not after:
        return False
    best_before = min(before) if lower else max(before)
    best_after = min(after) if lower else max(after)
    gain = (best_before - best_after) if lower else (best_after - best_before)
    return gain > GAIN * max(abs(best_before), 1e-12)


def load_state(out: Path, plan: str) -> dict[str, Any]:
    path = out / f"{plan}.json"
    return json.loads(path.read_text()) if path.exists() else {}


def save_state(out: Path, plan: str, state: dict[str, Any]) -> None:
    out.mkdir(parents=True, exist_ok=True)
    tmp = out / f"{plan}.json.tmp"
    tmp.write_text(json.dumps(state, indent=1, sort_keys=True))
    tmp.replace(out / f"{plan}.json")


def train_command(job: Job, run: Path, total: int) -> list[str]:
    if job.marl:  # no --resume: run_job clears a run that was cut short
        return [sys.executable, "-m", "agents.training.marl", "train", "--task", job.task, "--algo",
                job.algo, "--seed", str(job.seed), "--agent-steps", str(total),
                "--minutes", str(MARL_MINUTES), "--out", str(run), *job.extra]
    if (run / "checkpoints" / "latest.zip").exists() or any((run / "checkpoints").glob("*.zip")):
        return [sys.executable, str(ROOT / "train.py"), "--resume", str(run), "--timesteps", str(total)]
    return [sys.executable, str(ROOT / "train.py"), "--task", job.task, "--algo", job.algo,
            "--mode", job.mode, "--timesteps", str(total), "--seed", str(job.seed),
            "--eval-every", str(job.budget // 10), "--checkpoint-every", str(job.budget // 5),
            "--out", str(run), *job.extra]


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU-seconds of the running process ``pid`` and of its children it has
    waited for (``/proc/<pid>/stat``); None where that is not readable (not Linux, gone)."""
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None
    # after the command's name: state is field 3, utime..cstime fields 14-17 (proc(5))
    return sum(int(v) for v in fields[11:15]) / os.sysconf("SC_CLK_TCK")


def run_process(cmd: list[str], log: Path, progress: Callable[[float, float], None] | None = None,
                children: set[int] | None = None) -> tuple[int, float, float]:
    """Run ``cmd`` with one OpenMP thread, stdout and stderr appended to ``log``; its exit
    status, start time and CPU-seconds (user + system of the process and its children).
    ``progress(now, cpu_so_far)`` is called every :data:`POLL_S` seconds while it runs; the
    process's id is in ``children`` while it runs (for :meth:`Campaign.stop`)."""
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    started = time.time()
    with open(log, "a") as f:
        f.write(f"\n$ {' '.join(cmd)}\n")
        f.flush()
        proc = subprocess.Popen(cmd, stdout=f, stderr=subprocess.STDOUT, env=env, cwd=ROOT)
        if children is not None:
            children.add(proc.pid)
        wait, last = 0.05, started
        while True:
            pid, status, usage = os.wait4(proc.pid, os.WNOHANG)
            if pid:
                break
            if progress is not None and time.time() - last >= POLL_S:
                last = time.time()
                cpu = process_cpu_seconds(proc.pid)
                if cpu is not None:
                    progress(last, cpu)
            time.sleep(wait)
            wait = min(2 * wait, 1.0)  # short runs end promptly, long ones are polled calmly
        proc.returncode = os.waitstatus_to_exitcode(status)
        if children is not None:
            children.discard(proc.pid)
    return proc.returncode, started, usage.ru_utime + usage.ru_stime


class Campaign:
    """One plan's jobs and their state (one lock: the worker threads share the state file)."""

    def __init__(self, plan: str, jobs: list[Job], out: Path = OUT) -> None:
        self.plan, self.jobs, self.out = plan, jobs, Path(out)
        self.state = load_state(self.out, plan)
        self.lock = threading.Lock()
        self.stopping = threading.Event()
        self.children: set[int] = set()  # the training processes running now

    def stop(self, signum: int = signal.SIGTERM, frame: Any = None) -> None:
        """Stop on SIGTERM or SIGINT: start nothing new, pass the signal on to the running
        trainings (``train.py`` saves a checkpoint and exits) and keep their accounting; the
        jobs stay pending, for the next start to continue."""
        self.stopping.set()
        for pid in list(self.children):
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                pass

    def record(self, job: Job) -> dict[str, Any]:
        return self.state.setdefault(job.name, {"status": "pending", "segments": [], "cpu_s": 0.0,
                                                "total": job.budget, "extended": False})

    def update(self, job: Job, **changes: Any) -> None:
        with self.lock:
            self.record(job).update(changes)
            save_state(self.out, self.plan, self.state)

    def fold_running(self, job: Job) -> None:
        """Add the segment and CPU of a process the campaign lost track of (it was killed
        while the process ran) to the job's, as far as the last refresh saw them."""
        running = self.record(job).get("running")
        if running:
            rec = self.record(job)
            self.update(job, segments=rec["segments"] + [running[:2]],
                        cpu_s=round(rec["cpu_s"] + running[2], 1), running=None)

    def run_job(self, job: Job) -> None:
        run, log = self.out / job.name, self.out / f"{job.name}.log"
        self.out.mkdir(parents=True, exist_ok=True)
        self.fold_running(job)
        while True:
            rec = dict(self.record(job))
            if rec["status"] in ("exported", "failed") or self.stopping.is_set():
                return
            total = rec["total"]
            if job.marl and run.exists():  # a MARL run cut short starts again (it has no --resume)
                shutil.rmtree(run)
            started = round(time.time(), 1)

            def progress(now: float, cpu: float, started: float = started) -> None:
                self.update(job, running=[started, round(now, 1), round(cpu, 1)])

            code, started, cpu = run_process(train_command(job, run, total), log, progress, self.children)
            segments = rec["segments"] + [[round(started, 1), round(time.time(), 1)]]
            self.update(job, segments=segments, cpu_s=round(rec["cpu_s"] + cpu, 1), running=None)
            if self.stopping.is_set():
                return  # stopped by stop(): pending, whatever the process's exit status
            if code != 0:
                self.update(job, status="failed", error=f"train.py exited with {code}; see {log.name}")
                return
            if not job.marl and (trained_steps(run) or 0) < total:
                return  # stopped short (a SIGTERM): pending, continued by the next start
            if job.extend and total < MAX_STEPS and still_improving(run / "eval.csv", job.task, total):
                self.update(job, total=min(2 * total, MAX_STEPS), extended=True)
                continue
            break
        spans = ",".join(f"{a}:{b}" for a, b in self.record(job)["segments"])
        cpu = str(self.record(job)["cpu_s"])
        label = ["--label", job.label] if job.label else []
        # a MARL run trained in one segment and keeps its best actor only
        sb3 = ["--segments", spans, "--cpu-seconds", cpu]
        exports = [["--cpu-seconds", cpu]] if job.marl else [sb3, [*sb3, "--final"]]
        for extra in exports:
            code, _, _ = run_process([sys.executable, "-m", "agents.policies.zoo", "export", str(run),
                                      *extra, *label], log)
            if code != 0:
                self.update(job, status="failed", error=f"zoo export exited with {code}; see {log.name}")
                return
        self.update(job, status="exported")

    def run(self, jobs: int) -> None:
        queue = [j for j in self.jobs if self.record(j)["status"] not in ("exported", "failed")]
        lock = threading.Lock()

        def worker() -> None:
            while True:
                with lock:
                    if not queue or self.stopping.is_set():
                        return
                    job = queue.pop(0)
                self.run_job(job)

        main_thread = threading.current_thread() is threading.main_thread()
        previous = {sig: signal.signal(sig, self.stop) for sig in STOP_SIGNALS} if main_thread else {}
        try:
            threads = [threading.Thread(target=worker) for _ in range(jobs)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
        finally:
            for sig, handler in previous.items():
                signal.signal(sig, handler)


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(prog="python -m agents.training.campaign",
                                description=__doc__.split("\n\n")[0])
    p.add_argument("plan", choices=sorted(PLANS))
    p.add_argument("--tasks", default=",".join(mrenvs.TASKS), help="comma-separated tasks (default: all)")
    p.add_argument("--seeds", default="0,1,2,3,4", help="comma-separated seeds (default: 0-4)")
    p.add_argument("--jobs", type=int, default=2, help="trainings at a time (default: 2)")
    p.add_argument("--budget", type=int, default=None,
                   help=f"agent-steps per run before any extension (default: headline {HEADLINE_STEPS:,}, "
                        f"matched {MATCHED_STEPS:,})")
    p.add_argument("--out", default=str(OUT), help="folder of the runs, their logs and the plan's state")
    p.add_argument("--dry-run", action="store_true", help="list the jobs and their state; run nothing")
    p.add_argument("--retry-failed", action="store_true", help="run failed jobs again")
    args = p.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    for t in tasks:
        if t not in mrenvs.TASKS:
            p.error(f"--tasks: unknown task {t!r}; tasks are {list(mrenvs.TASKS)}")
    try:
        seeds = [int(s) for s in args.seeds.split(",") if s]
    except ValueError:
        p.error(f"--seeds: expected comma-separated integers, got {args.seeds!r}")
    budget = DEFAULT_BUDGETS[args.plan] if args.budget is None else args.budget
    if args.jobs < 1 or budget < 1:
        p.error("--jobs and --budget must be >= 1")
    campaign = Campaign(args.plan, PLANS[args.plan](tasks, seeds, budget), Path(args.out))
    if args.retry_failed:
        for job in campaign.jobs:
            if campaign.record(job)["status"] == "failed":
                campaign.update(job, status="pending")
    if args.dry_run:
        for job in campaign.jobs:
            rec = campaign.record(job)
            print(f"{job.name}: {rec['status']}, {rec['total']:,} agent-steps"
                  f"{' (extended)' if rec['extended'] else ''}, {rec['cpu_s']:.0f} CPU-s")
        return
    campaign.run(args.jobs)


if __name__ == "__main__":
    main()
