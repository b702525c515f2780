"""``python -m odemorph.bench``: ``lasa-bench``'s sweep with every job a Ray task.

The flags are ``lasa-bench``'s (``--shapes``, ``--methods``, ``--protocols``, ``--trials``,
``--out``, ``--resume``, ``--report-only``, every training flag), plus ``--ray ADDRESS``:
``auto`` joins the cluster this machine belongs to, ``host:port`` a given one, and none starts
a local Ray instance. Each job (one shape, protocol, method and seed) is one task that calls
the library through this package and asks for the CPUs it trains on. The task writes the job's
trial file itself, atomically, so a worker killed mid-job leaves no trial and Ray's retry runs
the job again. The driver writes the report once every job has ended: the directory then holds
what ``lasa-bench`` writes, trial for trial.
"""

from __future__ import annotations

import argparse
import sys
import time
from typing import Optional, Sequence

from ._odemorph import bench as _native

Sweep = _native.Sweep

#: Ray retries a task whose worker died this many times (a task that raised is not retried).
MAX_RETRIES = 3


def _run_job(argv: list, job: tuple, started) -> dict:
    """One job on a Ray worker: the sweep of ``argv`` runs it and writes its trial. The
    ``started`` actor hears of it first (for the driver's count of running jobs).
    """
    started.add.remote(job)
    return Sweep(argv).run_job(job)


def _started_actor(ray):
    """An actor that keeps the jobs whose task has begun (no CPU of its own)."""

    @ray.remote(num_cpus=0)
    class Started:
        def __init__(self):
            self.jobs = set()

        def add(self, job):
            self.jobs.add(tuple(job))

        def get(self):
            return self.jobs

    return Started.remote()


class _Status:
    """Counts of the jobs, one line per finished job, and a status line on a terminal."""

    def __init__(self, total: int, stream):
        self.total, self.done, self.failed = total, 0, 0
        self.stream = stream
        self.tty = stream.isatty()

    def line(self, text: str, running: int) -> None:
        counts = f"done {self.done}, running {running}, failed {self.failed} of {self.total}"
        if self.tty:
            width = 30
            filled = width * (self.done + self.failed) // max(self.total, 1)
            bar = "#" * filled + "-" * (width - filled)
            above = f"{text}\n" if text else ""
            self.stream.write(f"\r\033[K{above}[{bar}] {counts}")
        elif text:
            self.stream.write(f"{text} ({counts})\n")
        self.stream.flush()

    def close(self) -> None:
        if self.tty:
            self.stream.write("\n")
            self.stream.flush()


def _connect(address: Optional[str]):
    import ray

    if not ray.is_initialized():
        if address is None:
            ray.init(include_dashboard=False, logging_level="WARNING")
        else:
            ray.init(address=address, logging_level="WARNING")
    return ray


def run(argv: Sequence[str], address: Optional[str] = None, stream=None) -> int:
    """Runs the sweep of ``lasa-bench`` flags ``argv`` on the Ray cluster at ``address``
    (``None``: a local instance, or the one this process already joined), with progress on
    ``stream`` (standard error by default). Returns the exit status: 0, 1 if a job failed
    (the report then holds the others and lists it), 130 if interrupted.
    """
    argv = list(argv)
    stream = sys.stderr if stream is None else stream
    sweep = Sweep(argv)
    sweep.write_config()
    jobs = sweep.jobs()
    status = _Status(len(jobs), stream)
    reuse = sweep.resume or sweep.report_only
    to_run, not_run, failures = [], [], []
    for job in jobs:
        saved = sweep.saved(job) if reuse else None
        if saved is not None:
            status.done += 1
            status.line(f"{saved['summary']} [saved]", 0)
        elif sweep.report_only:
            not_run.append(job)
        else:
            to_run.append(job)
    start = time.monotonic()
    if to_run:
        ray = _connect(address)
        start = time.monotonic()  # the jobs' wall time, as lasa-bench's, without Ray's start
        task = ray.remote(_run_job)
        started = _started_actor(ray)
        pending = {}
        for job in to_run:
            ref = task.options(
                num_cpus=sweep.threads(job),
                max_retries=MAX_RETRIES,
                retry_exceptions=False,
                name=f"odemorph.bench:{sweep.name(job)}",
            ).remote(argv, job, started)
            pending[ref] = job

        def running() -> int:
            begun = ray.get(started.get.remote())
            return sum(tuple(job) in begun for job in pending.values())

        try:
            while pending:
                finished, _ = ray.wait(list(pending), num_returns=1, timeout=10.0)
                if not finished and status.tty:
                    status.line("", running())
                for ref in finished:
                    job = pending.pop(ref)
                    try:
                        text = ray.get(ref)["summary"]
                        status.done += 1
                    except Exception as e:  # the job's own error: report it, go on
                        name, message = sweep.name(job), _cause(e)
                        if not message.startswith(name):
                            message = f"{name}: {message}"
                        failures.append(message)
                        status.failed += 1
                        text = f"{message} [failed]"
                    status.line(text, running())
        except KeyboardInterrupt:
            for ref in pending:
                ray.cancel(ref, force=True)
            status.close()
            print("interrupted: the finished jobs' trials are saved (--resume goes on)", file=stream)
            return 130
    status.close()
    wall = None if sweep.report_only else time.monotonic() - start
    md = sweep.write_report(failures, not_run, wall)
    print(md, end="")
    print(f"wrote {sweep.out}")
    if failures:
        print(
            f"{len(failures)} of {len(jobs)} jobs failed (the tables hold the others): "
            + "; ".join(failures),
            file=stream,
        )
        return 1
    return 0


def _cause(e: Exception) -> str:
    """The message of a task's own exception (Ray wraps it with the remote traceback)."""
    cause = getattr(e, "cause", None)
    return str(cause) if cause is not None else str(e)


def main(argv: Optional[Sequence[str]] = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m odemorph.bench",
        description="lasa-bench's sweep on a Ray cluster; every other flag is lasa-bench's "
        "(listed below).",
        epilog=Sweep.help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
        add_help=True,
    )
    parser.add_argument(
        "--ray",
        metavar="ADDRESS",
        default=None,
        help="`auto` (the cluster this machine is in) or host:port; none starts a local Ray",
    )
    ours, rest = parser.parse_known_args(argv)
    try:
        return run(rest, ours.ray)
    except ValueError as e:  # a bad flag or setting: clap's or the library's message
        print(str(e).rstrip(), file=sys.stderr)
        return 2
    except ConnectionError as e:  # no Ray cluster at --ray ADDRESS
        print(f"error: --ray {ours.ray}: {e}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    # The tasks' functions must belong to `odemorph.bench`, which every worker imports, not to
    # this `__main__`.
    from odemorph.bench import main as _main

    sys.exit(_main())
