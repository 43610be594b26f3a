"""Run :func:`radlog.audit.core.audit_log` over many logs: locally in a process pool, or on Ray.

* :func:`expand_inputs` turns the command line's LOG arguments into the list of logs: a file is a log; a capture
  dir is one log; any other directory contributes every non-hidden file and capture dir beneath it (so a
  folder with unrelated files gives an error row for each of them).
* :func:`run_audit` audits them with ``engine="local"`` (``concurrent.futures.ProcessPoolExecutor``, spawn
  context; one worker runs in this process) or ``engine="ray"`` (``ray.init(address=…)``: a running cluster, or a
  local instance when no address is given; the logs must be readable at the same paths on the workers).
  Rows come back in input order whatever the completion order; a progress bar runs on stderr.
* :func:`audit_table` / :func:`write_table` / :func:`format_summary`: the polars table, its parquet file
  (atomic) and the short stderr summary.
"""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from radlog.audit.core import VERDICTS, AuditConfig, AuditRow, audit_log, column_types, is_capture_dir
from radlog.errors import InputError, OutputError
from radlog.fsutil import atomic_write_parquet

if TYPE_CHECKING:
    import polars as pl

ENGINES = ("local", "ray")
"""Execution engines of ``--engine``."""


@dataclass(frozen=True)
class AuditRun:
    """An audit's rows and how it ran."""

    rows: list[AuditRow]
    """One row per log, in input order."""
    engine: str
    """``local`` or ``ray``."""
    workers: int
    """Worker processes used (for Ray: the CPUs of the cluster, or the requested parallelism)."""
    wall_s: float
    """Wall time of the whole audit (s)."""


def expand_inputs(paths: Iterable[str]) -> list[str]:
    """The logs named by ``paths`` (see the module doc); raises :class:`InputError` when none is given."""
    out: list[str] = []
    for raw in paths:
        p = Path(raw)
        if p.is_dir() and not is_capture_dir(p):
            out.extend(_walk(p))
        else:
            out.append(raw)  # a file, a capture dir, or a missing path (an error row)
    if not out:
        raise InputError("radlog audit: no logs given (LOG... : MCAP files, capture dirs, or folders of them)")
    return out


def _walk(folder: Path) -> list[str]:
    found: list[str] = []
    for child in sorted(folder.iterdir()):
        if child.name.startswith("."):
            continue
        if child.is_dir():
            found.extend([str(child)] if is_capture_dir(child) else _walk(child))
        elif child.is_file():
            found.append(str(child))
    return found


def _failed_row(path: str, err: BaseException) -> AuditRow:
    text = " ".join(str(err).split()) or type(err).__name__
    return AuditRow(log=path, verdict="failed", error=f"{path}: worker failed: {text}")


def run_audit(
    paths: list[str],
    config: AuditConfig,
    *,
    engine: str = "local",
    workers: int | None = None,
    address: str | None = None,
    quiet: bool | None = None,
) -> AuditRun:
    """Audit ``paths`` (already expanded) with ``engine``; ``workers`` None: one per CPU (at most one per log)."""
    from radlog.progress import Progress

    config.validate()
    if engine not in ENGINES:
        raise InputError(f"--engine must be one of {', '.join(ENGINES)}, got '{engine}'")
    if workers is not None and workers < 1:
        raise InputError(f"--workers must be >= 1, got {workers}")
    if address is not None and engine != "ray":
        raise InputError("--address is for --engine ray")
    t0 = time.perf_counter()
    n = len(paths)
    rows: list[AuditRow | None] = [None] * n
    with Progress(n, "audit", unit="logs", quiet=quiet) as progress:

        def done(i: int, row: AuditRow) -> None:
            rows[i] = row
            progress.advance()

        if engine == "local":
            used = _run_local(paths, config, workers, done)
        else:
            used = _run_ray(paths, config, workers, address, done)
    final = [
        r if r is not None else _failed_row(p, RuntimeError("no result")) for p, r in zip(paths, rows, strict=True)
    ]
    return AuditRun(final, engine, used, time.perf_counter() - t0)


def _run_local(
    paths: list[str], config: AuditConfig, workers: int | None, done: Callable[[int, AuditRow], None]
) -> int:
    import concurrent.futures as cf
    import multiprocessing

    n_workers = min(workers or os.cpu_count() or 1, len(paths))
    if n_workers <= 1:
        for i, p in enumerate(paths):
            done(i, audit_log(p, config))
        return 1
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=n_workers, mp_context=ctx, initializer=_single_threaded) as pool:
        futures = {pool.submit(audit_log, p, config): i for i, p in enumerate(paths)}
        try:
            for fut in cf.as_completed(futures):
                i = futures[fut]
                try:
                    done(i, fut.result())
                except Exception as err:
                    done(i, _failed_row(paths[i], err))
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise
    return n_workers


def _single_threaded() -> None:
    """Worker initializer: one thread per worker process for BLAS/OpenMP and polars (the pool is the parallelism)."""
    from radlog.threads import POOL_ENV_VARS

    for var in (*POOL_ENV_VARS, "POLARS_MAX_THREADS"):
        os.environ[var] = "1"
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return
    threadpool_limits(1)


def _audit_log_single_threaded(path: str, config: AuditConfig) -> AuditRow:
    """:func:`audit_log` in a Ray worker, after :func:`_single_threaded`."""
    _single_threaded()
    return audit_log(path, config)


def _run_ray(
    paths: list[str],
    config: AuditConfig,
    workers: int | None,
    address: str | None,
    done: Callable[[int, AuditRow], None],
) -> int:
    try:
        import ray
    except ImportError as err:
        raise InputError("--engine ray needs Ray: pip install 'radlog[ray]' (or pip install ray)") from err

    started = False
    handlers = _signal_handlers()  # ray.init installs its own SIGTERM handler, which ray.shutdown leaves behind
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is not None:
            kwargs["address"] = address
        elif workers is not None:
            kwargs["num_cpus"] = workers
        try:
            ray.init(**kwargs)
        except Exception as err:
            raise InputError(f"--engine ray: cannot start or reach Ray ({' '.join(str(err).split())})") from err
        started = True
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_audit_log_single_threaded)
        absolute = [str(Path(p).absolute()) for p in paths]
        refs = {remote.remote(p, config): i for i, p in enumerate(absolute)}
        pending = list(refs)
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                i = refs[ref]
                try:
                    row = ray.get(ref)
                    row.log = paths[i]
                    done(i, row)
                except Exception as err:
                    done(i, _failed_row(paths[i], err))
        cpus = int(ray.cluster_resources().get("CPU", 0)) or (workers or 1)
    finally:
        if started:
            ray.shutdown()
            _restore_signal_handlers(handlers)
    return min(cpus, workers) if workers else cpus


def _signal_handlers() -> dict[int, Any]:
    """The SIGINT and SIGTERM handlers now (empty outside the main thread, where they cannot be set)."""
    import signal
    import threading

    if threading.current_thread() is not threading.main_thread():
        return {}
    return {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}


def _restore_signal_handlers(handlers: dict[int, Any]) -> None:
    """Put back the handlers :func:`_signal_handlers` saw (a host's Ctrl-C and SIGTERM keep working after a Ray
    audit that started and stopped Ray itself)."""
    import signal

    for signum, handler in handlers.items():
        if handler is not None:
            signal.signal(signum, handler)


# ------------------------------------------------------------------------------------------------------------
# the table and the summary


def audit_table(rows: list[AuditRow]) -> pl.DataFrame:
    """The rows as a polars DataFrame with a fixed schema (columns of :class:`AuditRow`)."""
    import polars as pl

    kinds = {"str": pl.String, "float": pl.Float64, "int": pl.Int64, "bool": pl.Boolean}
    schema = {name: kinds[kind] for name, kind in column_types().items()}
    return pl.DataFrame([r.as_dict() for r in rows], schema=schema, orient="row")


def write_table(df: pl.DataFrame, path: str) -> None:
    """Write ``df`` as parquet to ``path`` atomically (temp file beside it, then rename)."""
    target = Path(path)
    if target.is_dir():
        raise OutputError(f"{target}: is a directory")
    if not target.parent.resolve().is_dir():
        raise OutputError(f"{target}: the folder {target.parent} does not exist")
    atomic_write_parquet(target, df)


def _fmt(value: float | None, spec: str) -> str:
    return "-" if value is None else format(value, spec)


def format_summary(run: AuditRun, *, max_listed: int = 20) -> str:
    """A short human summary: counts per verdict, then one line per log that is not ``ok`` (for stderr)."""
    counts = Counter(r.verdict for r in run.rows)
    head = ", ".join(f"{counts.get(v, 0)} {v}" for v in VERDICTS)
    n = len(run.rows)
    rate = n / run.wall_s if run.wall_s > 0 else float("inf")
    lines = [
        f"audit: {n} log(s) in {run.wall_s:.1f} s ({rate:.2f} logs/s; {run.engine}, {run.workers} worker(s)): {head}"
    ]
    listed = [r for r in run.rows if r.verdict != "ok"]
    for r in listed[:max_listed]:
        if r.verdict == "failed":
            lines.append(f"  failed      {r.error}")
        elif r.verdict == "no-nominal":
            lines.append(
                f"  no-nominal  {r.log}: no /tf_static to compare with; MARE {_fmt(r.mare_px_inliers, '.2f')} px "
                f"(inliers), {_fmt(r.inlier_fraction and 100 * r.inlier_fraction, '.0f')} % inliers"
            )
        else:
            lines.append(
                f"  {r.verdict:<10}  {r.log}: rotation {_fmt(r.rotation_diff_deg, '.2f')} deg, "
                f"translation {_fmt(r.translation_diff_cm, '.1f')} cm from nominal, "
                f"MARE {_fmt(r.mare_px_inliers, '.2f')} px (inliers)"
                + (", change-point alarm" if r.decalibrated else "")
            )
    if len(listed) > max_listed:
        lines.append(f"  ... {len(listed) - max_listed} more in the table")
    return "\n".join(lines)


def print_summary(run: AuditRun) -> None:
    """Print :func:`format_summary` on stderr."""
    print(format_summary(run), file=sys.stderr)


__all__ = [
    "ENGINES",
    "AuditRun",
    "audit_table",
    "expand_inputs",
    "format_summary",
    "print_summary",
    "run_audit",
    "write_table",
]
