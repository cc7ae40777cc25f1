"""The local process pool when a worker dies: jobs in flight are reported lost, jobs not yet
started run in a fresh pool, and nothing is silently dropped."""

import os
import signal
from concurrent.futures.process import BrokenProcessPool

import pytest

from qvision.executors import ProcessExecutor, WorkerDiedError


def square(x):
    return x * x


def die_on_three(x):
    if x == 3:
        os.kill(os.getpid(), signal.SIGKILL)  # as the OOM killer would
    return x * x


def test_a_pool_that_breaks_before_a_job_starts_runs_it_in_a_fresh_pool(monkeypatch):
    pool = ProcessExecutor(2)
    try:
        submit, calls = pool.pool.submit, []

        def flaky(fn, item):  # the pool broke between two waits: the next submit refuses
            calls.append(item)
            if len(calls) == 3:
                raise BrokenProcessPool("a child process terminated abruptly")
            return submit(fn, item)

        monkeypatch.setattr(pool.pool, "submit", flaky)
        results = dict(pool.map_unordered(square, range(6)))
    finally:
        pool.close()
    assert sorted(results) == list(range(6))
    lost = [k for k, v in results.items() if isinstance(v, WorkerDiedError)]
    # Only jobs that were running when the pool broke are lost; every other one is squared.
    assert all(results[k] == k * k for k in range(6) if k not in lost)
    assert len(lost) <= 2 and 2 not in lost


def test_a_worker_killed_mid_job_costs_only_the_jobs_in_flight():
    pool = ProcessExecutor(2)
    try:
        results = dict(pool.map_unordered(die_on_three, range(8)))
    finally:
        pool.close()
    assert sorted(results) == list(range(8))
    assert isinstance(results[3], WorkerDiedError)
    lost = [k for k, v in results.items() if isinstance(v, WorkerDiedError)]
    assert len(lost) <= 2
    assert all(results[k] == k * k for k in range(8) if k not in lost)


@pytest.mark.parametrize("workers", [1, 2])
def test_every_job_answers_once(workers):
    pool = ProcessExecutor(workers)
    try:
        results = list(pool.map_unordered(square, range(10)))
    finally:
        pool.close()
    assert sorted(results) == [(k, k * k) for k in range(10)]
