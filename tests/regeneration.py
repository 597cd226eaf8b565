"""Regenerate the committed modules of generated/ in other processes and compare them byte
for byte (the drift test of test_generated.py).

The committed modules are split into two shares of about equal generation time, each checked
by ``check_committed`` in its own process under its own PYTHONHASHSEED. A serial test session
starts the two checks one after the other in the background as soon as the drift test is
collected (conftest.py), at low priority: the serial suite runs on one core and the
regeneration on the other, so by the time the drift test runs its result is ready. Under
pytest-xdist (the README's ``pytest -n 2``) the workers keep both cores busy, and the drift
test starts both checks when it runs and waits for them.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
SEEDS = ("0", "12345")

# check_committed on a share of the committed modules: argv[1] the folder, argv[2] the share
# as JSON [first-order {preset: {v: [H]}}, second-order {...}]; prints {"stale": [...], "extra": [...]}
CHECK = ("import json, sys; from qvsym.codegen import committed; "
         "first, second = ({m: {int(v): hs for v, hs in by_v.items()} for m, by_v in d.items()} "
         "for d in json.loads(sys.argv[2])); "
         "committed.COMMITTED, committed.COMMITTED_SECOND_ORDER = first, second; "
         "stale, extra = committed.check_committed(sys.argv[1]); "
         "print(json.dumps({'stale': stale, 'extra': extra}))")

_background = {}


def shares(n_dof_of):
    """The committed modules split into two shares of about equal generation time (largest
    first, each to the lighter share). Time grows about as n_dof**2 * H**1.5, a second-order
    companion costs about half a first-order module (measured on the presets: `qvsym generate
    --all` prints the time of each group)."""
    from qvsym.codegen import committed

    units = [(1.0, "first", m, v, H) for m, by_v in committed.COMMITTED.items() for v, hs in by_v.items() for H in hs]
    units += [(0.5, "second", m, v, H) for m, by_v in committed.COMMITTED_SECOND_ORDER.items()
              for v, hs in by_v.items() for H in hs]
    units.sort(key=lambda u: -u[0] * n_dof_of(u[2]) ** 2 * u[4] ** 1.5)
    result, load = [({}, {}), ({}, {})], [0.0, 0.0]
    for factor, kind, m, v, H in units:
        i = 0 if load[0] <= load[1] else 1
        load[i] += factor * n_dof_of(m) ** 2 * H ** 1.5
        result[i][0 if kind == "first" else 1].setdefault(m, {}).setdefault(v, []).append(H)
    return result


def preset_shares():
    from qvsym.model.catalog import load_model

    return shares(lambda name: load_model(name).n_dof)


def _env():
    env = dict(os.environ)
    env.pop("QVSYM_GENERATED", None)
    return env


def _start(share, seed, nice=0):
    def lower_priority():
        os.nice(nice)

    return subprocess.Popen([sys.executable, "-c", CHECK, str(REPO / "generated"), json.dumps(share)],
                            env=dict(_env(), PYTHONHASHSEED=seed), cwd=REPO / "tests", stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, preexec_fn=lower_priority if nice else None)


def start_in_background():
    """Start the check of the first share (niced), unless started; returns [(share, seed)]."""
    if "jobs" not in _background:
        _background["jobs"] = list(zip(preset_shares(), SEEDS))
        _background["procs"] = [_start(*_background["jobs"][0], nice=10)]
    return _background["jobs"]


def advance_background():
    """Start the next share's check once the previous one has ended (one core at a time)."""
    procs, jobs = _background.get("procs"), _background.get("jobs")
    if procs and len(procs) < len(jobs) and procs[-1].poll() is not None:
        procs.append(_start(*jobs[len(procs)], nice=10))


def background_results(timeout=1800):
    """[(share, seed)] checked and [(seed, returncode, output)] of the background checks
    (started now if they were not)."""
    jobs = start_in_background()
    procs = _background["procs"]
    procs += [_start(share, seed) for share, seed in jobs[len(procs):]]   # the suite waits: both cores
    results = []
    for (share, seed), proc in zip(jobs, procs):
        out, _ = proc.communicate(timeout=timeout)
        results.append((seed, proc.returncode, out))
    return jobs, results


def stop_background():
    """End the background checks if they still run (the session ended before the drift test)."""
    for proc in _background.get("procs", ()):
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def regenerate_in_parallel(shares_and_seeds):
    """Run the checks of [(share, seed), ...] at once, each in its own process; returns
    [(seed, returncode, output)]."""
    procs = []
    for share, seed in shares_and_seeds:
        procs.append((seed, subprocess.Popen(
            [sys.executable, "-c", CHECK, str(REPO / "generated"), json.dumps(share)],
            env=dict(_env(), PYTHONHASHSEED=seed), cwd=REPO / "tests", stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT, text=True)))
    return [(seed, p.returncode, out) for seed, p in procs for out, _ in [p.communicate(timeout=900)]]
