"""Mutation testing of the core modules with mutmut, and the score the README quotes.

mutmut (configured in ``[tool.mutmut]`` of ``pyproject.toml``) copies the package to
``mutants/``, makes every single-line bug its operators know (a flipped comparison, ``and``
for ``or``, a changed constant, a dropped argument, ...) in the core modules, records which
tests call which function, and runs, for each mutant, only the tests that cover it.  A
mutant no test notices *survives*.  Some survivors change nothing observable (``dtype=float``
dropped where the array is float already): those are *equivalent*, listed with the reason in
``mutation/equivalent.toml``, and left out of the score.

    python scripts/mutation.py run                    # every core module (hours)
    python scripts/mutation.py run rrr_analysis/trajectories.py rrr_analysis/analysis
    python scripts/mutation.py run --again rrr_analysis/trajectories.py  # after new tests
    python scripts/mutation.py run --rest rrr_analysis/trajectories.py   # resume a stopped run
    python scripts/mutation.py score                  # write mutation/results.json
    python scripts/mutation.py survivors [MODULE ...] # the surviving mutants' diffs
    python scripts/mutation.py check-kills --sample 20 [MODULE ...]  # are the kills real?

``run`` then ``score``: the score is the share of surviving non-equivalent mutants among the
non-equivalent mutants of each module that was run in full, written to
``mutation/results.json`` (with the commit and mutmut's version); the README's mutation table
is generated from that file (``scripts/readme_tables.py mutation``).  A module not run in
full now keeps the score it had in that file while its source is unchanged since the commit
it was measured at (``carry``).  Mutants that no test
calls in-process ("no tests": code reached only by a subprocess, or not at all) count as
survivors.  Timeouts count as killed, as mutmut counts them.
"""

from __future__ import annotations

import argparse
import contextlib
import fnmatch
import functools
import json
import os
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "mutation" / "results.json"
EQUIVALENT = ROOT / "mutation" / "equivalent.toml"
#: survivors run again alone by ``verify``, and their verdicts there
VERIFIED = ROOT / "mutants" / "verified.json"
#: killed mutants drawn at random and run again alone by ``check-kills``, and their verdicts
KILLS_CHECKED = ROOT / "mutants" / "kills-checked.json"
KILLED = {"killed", "timeout", "caught by type check"}
#: mutmut's verdicts of a mutant no test noticed ("no tests": none calls it in-process)
SURVIVED = {"survived", "no tests", "suspicious", "segfault"}


def _fail(message):
    """Bad input: the message on stderr, exit status 2."""
    print(f"mutation: error: {message}", file=sys.stderr)
    raise SystemExit(2)


def _mutmut():
    exe = Path(sys.executable).with_name("mutmut")
    return [str(exe)] if exe.exists() else [sys.executable, "-m", "mutmut"]


def _mutmut_run():
    """mutmut for ``run``: its fork server then hands each mutant's tests to pytest fastest
    first, as its fork runner does (``scripts/mutmut_fastest_first.py``)."""
    return [sys.executable, str(ROOT / "scripts" / "mutmut_fastest_first.py")]


def _config() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["mutmut"]


def core_patterns() -> list[str]:
    """The path patterns of the mutated modules (``only_mutate`` in pyproject.toml)."""
    return list(_config()["only_mutate"])


def core_files() -> list[str]:
    """Every mutated module, as a path relative to the repository (``only_mutate`` less
    ``do_not_mutate``)."""
    skip = _config().get("do_not_mutate", [])
    files = sorted(str(p.relative_to(ROOT)) for p in (ROOT / "rrr_analysis").rglob("*.py"))
    return [f for f in files if any(fnmatch.fnmatch(f, p) for p in core_patterns())
            and not any(fnmatch.fnmatch(f, p) for p in skip)]


def module_of(mutant: str) -> str:
    """``rrr_analysis.kinematics.inverse.x_ik__mutmut_3`` ->
    ``rrr_analysis/kinematics/inverse.py``."""
    parts = mutant.split(".")
    for n in range(len(parts), 0, -1):
        path = "/".join(parts[:n])
        if (ROOT / f"{path}.py").exists():
            return f"{path}.py"
        if (ROOT / path / "__init__.py").exists() and n < len(parts) and not (
                ROOT / path / f"{parts[n]}.py").exists():
            return f"{path}/__init__.py"
    raise ValueError(f"{mutant}: no module of the package")


def _selected(args_modules) -> list[str]:
    files = core_files()
    if not args_modules:
        return files
    chosen = []
    for m in args_modules:
        m = m.rstrip("/")
        hit = [f for f in files if f == m or f.startswith(m + "/")]
        if not hit:
            _fail(f"{m!r} is not a core module "
                             f"(the patterns are {core_patterns()})")
        chosen += hit
    return sorted(set(chosen))


def _glob(path: str) -> str:
    """The mutant-name pattern of one module."""
    mod = path[:-3].replace("/", ".")
    if mod.endswith(".__init__"):
        mod = mod[: -len(".__init__")]
        # a package's own functions: rrr_analysis.controllers.x_name__mutmut_1
        return f"{mod}.x*"
    return f"{mod}.*"


def _env() -> dict:
    """The environment of the mutants' test runs: the compiled code of the mutants in a cache
    of their own, not among the user's libraries, and no report section kept between runs
    (a section computed by the unmutated code would stand in for every mutant's: its key is
    the source, the same for all of them)."""
    return {**os.environ, "MPLBACKEND": "Agg", "RRR_ANALYSIS_QUIET": "1",
            "RRR_ANALYSIS_CACHE": str(ROOT / "mutants" / ".rrr-cache"),
            "RRR_ANALYSIS_SECTION_CACHE": "0"}


def _changed(path: str) -> bool:
    """Whether the module changed since mutmut made its mutants (mutmut's own test: the
    source newer than its copy in mutants/, or no copy)."""
    copy = ROOT / "mutants" / path
    return not copy.exists() or (ROOT / path).stat().st_mtime > copy.stat().st_mtime


def not_killed(status: dict[str, str], files) -> list[str]:
    """The mutants of the modules ``files`` that are not killed, sorted."""
    chosen = set(files)
    return [n for n, st in sorted(status.items()) if st not in KILLED and module_of(n) in chosen]


def to_run_again(status: dict[str, str], equiv, files) -> list[str]:
    """The mutants of the modules ``files`` that ``run --again`` runs: those not killed,
    and those judged equivalent (each must still survive: ``score`` refuses an entry that
    no longer does), sorted."""
    chosen = set(files)
    return sorted(set(not_killed(status, files)) | {n for n in equiv if module_of(n) in chosen})


def not_run(status: dict[str, str], files) -> list[str]:
    """The mutants of the modules ``files`` that mutmut has not run yet, sorted."""
    chosen = set(files)
    return [n for n, st in sorted(status.items()) if st == "not checked" and module_of(n) in chosen]


def run(modules, max_children=None, again=False, rest=False) -> int:
    """Run mutmut on the mutants of these modules; returns mutmut's exit status.

    With ``again``, only the mutants of these modules that are not yet killed (survived, no
    tests, not checked) or are judged equivalent, and every mutant of a module changed since
    its mutants were made: a killed mutant stays killed when tests are only added.  With
    ``rest``, only those mutmut has not run yet (a run that was stopped, resumed without
    running its survivors again, whose tests take the longest)."""
    files = _selected(modules)
    stale = []
    cmd = _mutmut_run() + ["run"]
    if max_children:
        cmd += ["--max-children", str(max_children)]
    if again or rest:
        # a module changed since its mutants were made is made anew by mutmut before it
        # runs, under names not known yet: all of its mutants run
        stale = [f for f in files if _changed(f)]
        pick = not_run if rest else (lambda st, fs: to_run_again(st, equivalents(), fs))
        names = pick(results(), [f for f in files if f not in stale])
        if not names and not stale:
            print("no mutant of these modules is left to run", flush=True)
            return 0
        cmd += names + [_glob(f) for f in stale]
    else:
        cmd += [_glob(f) for f in files] if modules else []
    # the verdicts alone of the mutants run now are of their last run: they are judged anew
    # (``rest`` runs only mutants never run, and those of modules made anew)
    forget_verdicts(VERIFIED, stale if rest else files)
    env = _env()
    print(" ".join(cmd), flush=True)
    return _call(cmd, cwd=ROOT, env=env)


def forget_verdicts(path: Path, files) -> None:
    """Drop from the verdicts file ``path`` those of the mutants of the modules ``files``."""
    if not path.exists():
        return
    chosen = set(files)
    done = json.loads(path.read_text())
    kept = {nm: v for nm, v in done.items() if module_of(nm) not in chosen}
    if kept != done:
        _save(path, kept)


def _call(cmd, timeout=None, **kwargs) -> int:
    """``subprocess.call`` in a session of its own, whose whole process group is killed when
    the wait ends in any exception (Ctrl-C, SIGTERM, the timeout): mutmut's forked workers
    and a test's own children go with it, where ``subprocess.call`` kills the child only."""
    with subprocess.Popen(cmd, start_new_session=True, **kwargs) as proc:
        try:
            return proc.wait(timeout=timeout)
        except BaseException:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
            raise


def results() -> dict[str, str]:
    """Every mutant mutmut knows of: name -> status."""
    out = subprocess.run(_mutmut() + ["results", "--all", "true"], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    status = {}
    for line in out.splitlines():
        name, sep, st = line.strip().rpartition(": ")
        if sep and name.startswith("rrr_analysis."):
            status[name] = st
    return status


def equivalents() -> dict[str, dict]:
    """The mutants judged equivalent: name -> {"line": mutated line, "reason": ...}."""
    if not EQUIVALENT.exists():
        return {}
    data = tomllib.loads(EQUIVALENT.read_text(encoding="utf-8"))
    return {e["name"]: e for e in data.get("mutant", [])}


def diff(name: str) -> str:
    return subprocess.run(_mutmut() + ["show", name], cwd=ROOT, capture_output=True,
                          text=True).stdout


def _added_lines(d: str) -> list[str]:
    return [ln[1:].strip() for ln in d.splitlines()
            if ln.startswith("+") and not ln.startswith("+++")]


def tally(status: dict[str, str], equiv, files, changed=lambda path: False) -> dict:
    """The score of mutmut's verdicts ``status`` (mutant name -> status), the names judged
    equivalent ``equiv`` left out, per module of ``files`` and over the modules run in full:
    the share of surviving non-equivalent mutants among the non-equivalent ones.  Timeouts
    and type-check failures count as killed; "no tests", "suspicious" and "segfault" as
    surviving (``score`` first puts in ``verify``'s verdicts: a "segfault" that crashes
    alone is killed); anything else (not checked, skipped) means the module was not run
    in full, and so does a source that ``changed(path)`` since its mutants were made
    (their verdicts are of the code before)."""
    by_module: dict[str, Counter] = {}
    for name, st in status.items():
        c = by_module.setdefault(module_of(name), Counter())
        c["total"] += 1
        if name in equiv:
            c["equivalent"] += 1
        elif st in KILLED:
            c["killed"] += 1
        elif st in SURVIVED:
            c["survived"] += 1
        else:  # not checked, skipped, interrupted: the module was not run in full
            c["unchecked"] += 1
    modules = {}
    for path in files:
        c = by_module.get(path, Counter())
        if not c["total"]:  # nothing to mutate (a package's __init__ of imports)
            continue
        entry = {k: c[k] for k in ("total", "killed", "survived", "equivalent", "unchecked")}
        counted = c["total"] - c["equivalent"]
        entry["complete"] = c["unchecked"] == 0 and not changed(path)
        entry["surviving_pct"] = (round(100.0 * c["survived"] / counted, 2)
                                  if entry["complete"] and counted else None)
        modules[path] = entry
    return totals(modules)


def totals(modules: dict) -> dict:
    """The score over the modules run in full, with the per-module entries ``modules``."""
    done = [m for m in modules.values() if m["complete"]]
    counted = sum(m["total"] - m["equivalent"] for m in done)
    survived = sum(m["survived"] for m in done)
    return {"modules": modules, "complete_modules": len(done), "core_modules": len(modules),
            "mutants": sum(m["total"] for m in done),
            "equivalent": sum(m["equivalent"] for m in done), "survived": survived,
            "surviving_pct": round(100.0 * survived / counted, 2) if counted else None}


def checked_modules(status: dict[str, str]) -> set[str]:
    """The modules of which this run has checked at least one mutant (equivalent or not):
    those whose entries in the equivalents list can be checked against a verdict now."""
    return {module_of(n) for n, st in status.items() if st != "not checked"}


def carry(previous: dict, fresh: dict, commit: str, unchanged) -> dict:
    """The score ``fresh`` (a ``tally`` of this run, at ``commit``) with the modules that
    were not run in full now taken from ``previous`` (the last ``results.json``) when they
    were run in full then and ``unchanged(path, then)`` says their source is the same as at
    that commit: the whole core takes days on a small machine, so it is run a few modules at
    a time, and each module's entry says the commit it was measured at."""
    modules = {}
    for path, entry in fresh["modules"].items():
        old = previous.get("modules", {}).get(path)
        then = old and old.get("commit", previous.get("commit"))
        if not entry["complete"] and old and old["complete"] and unchanged(path, then):
            modules[path] = {**old, "commit": then}
        else:
            modules[path] = {**entry, "commit": commit}
    return totals(modules)


def stale_equivalents(equiv, status: dict[str, str], diff) -> list[str]:
    """The entries of the equivalents list ``equiv`` that no longer hold for mutmut's
    verdicts ``status``: a mutant checked now that is not a survivor, or whose mutated line
    (in ``diff(name)``) is not the entry's.  Entries of modules not checked now, and
    mutants this run has not reached yet (a module stopped part-way), are not judged."""
    run_now = checked_modules(status)
    stale = []
    for name, e in equiv.items():
        if module_of(name) not in run_now or status.get(name) == "not checked":
            continue
        if status.get(name) not in SURVIVED:
            stale.append(f"{name}: {status.get(name, 'unknown')}, not a survivor")
        elif e["line"].strip() not in _added_lines(diff(name)):
            stale.append(f"{name}: its mutated line is no longer {e['line']!r}")
    return stale


def _unchanged(path: str, commit: str) -> bool:
    """Whether ``path`` is the same in the working tree as at ``commit``."""
    return subprocess.call(["git", "diff", "--quiet", commit, "--", path], cwd=ROOT,
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL) == 0


def score() -> dict:
    """Classify every mutant, check the equivalents list against the mutants, and write
    ``mutation/results.json``."""
    status = results()
    if VERIFIED.exists():  # a survivor or "segfault" run again alone: its verdict there
        status = verified(status, json.loads(VERIFIED.read_text()))
    equiv = equivalents()
    fresh = tally(status, equiv, core_files(), _changed)
    stale = stale_equivalents(equiv, status, diff)
    if stale:
        _fail("mutation/equivalent.toml is stale:\n  "
                         + "\n  ".join(stale))
    commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                            capture_output=True, text=True).stdout.strip()
    previous = json.loads(RESULTS.read_text(encoding="utf-8")) if RESULTS.exists() else {}
    out = carry(previous, fresh, commit, _unchanged)
    from importlib.metadata import version

    out = {"commit": commit, "mutmut": version("mutmut"), **out}
    fresh_kills = json.loads(KILLS_CHECKED.read_text()) if KILLS_CHECKED.exists() else {}
    if fresh_kills or "kills_checked" in previous:
        out["kills_checked"] = kills_record(previous.get("kills_checked", {}), fresh_kills,
                                            status)
    RESULTS.parent.mkdir(exist_ok=True)
    tmp = RESULTS.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(out, indent=1) + "\n", encoding="utf-8")
    tmp.replace(RESULTS)
    return out



def parse_test_ids(out: str) -> list[str]:
    """The test ids in the output ``out`` of ``mutmut tests-for-mutant``, one per line (an id
    can hold spaces: ``test_x[n given as a switch]``)."""
    return [t.strip() for t in out.splitlines() if t.strip().startswith("tests/")]


@functools.cache
def _tests_for(name: str) -> tuple[str, ...]:
    """The test ids that cover the mutant ``name``, from mutmut's stats (asked once a
    command: a timed-out mutant's tests are timed unmutated, then run with it)."""
    out = subprocess.run(_mutmut() + ["tests-for-mutant", name], cwd=ROOT, check=True,
                         capture_output=True, text=True).stdout
    return tuple(parse_test_ids(out))


#: pytest's exit statuses that mean a test failed (1) or a test module no longer imports (2)
FAILED = (1, 2)
#: a process ended by one of these signals crashed: a mutant that makes the package's C code
#: (CasADi) crash is caught by its tests as surely as one that makes them fail
CRASHES = frozenset(-int(s) for s in (signal.SIGSEGV, signal.SIGABRT, signal.SIGBUS,
                                       signal.SIGFPE))
#: the verdicts of a mutant run alone that count as killed
KILLED_ALONE = {"killed", "crashed", "timeout"}
#: seconds a mutant's tests may take alone before it counts as a timeout (mutmut's verdict
#: for a mutant that loops; no mutant's tests take a tenth of this unmutated)
ALONE_TIMEOUT_S = 1800


def _pytest(tests, mutant: str, *extra, timeout=ALONE_TIMEOUT_S) -> int:
    """pytest's exit status on the test ids ``tests`` in ``mutants/`` with the mutant
    ``mutant`` active ("": none), in a fresh process; TimeoutExpired after ``timeout`` s."""
    args = ["--rootdir=.", *tests, *_config().get("pytest_add_cli_args", [])]
    return _call([sys.executable, "-m", "pytest", *extra, *args],
                 cwd=ROOT / "mutants", env={**_env(), "MUTANT_UNDER_TEST": mutant},
                 stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, timeout=timeout)


def _alone(name: str, limit: float = ALONE_TIMEOUT_S) -> str:
    """The verdict on the mutant ``name`` of its tests run alone in a fresh pytest process:
    "killed" when a test fails or a test module no longer imports (pytest's exit status 1,
    2, or 4 while the same tests are collected without the mutant), "crashed" when the
    process dies of a crash signal (``CRASHES``), "timeout" after ``limit`` seconds,
    "survived" when all pass, else "exit N"."""
    tests = _tests_for(name)
    try:
        rc = _pytest(tests, name, "-x", "-q", timeout=limit)
    except subprocess.TimeoutExpired:
        return "timeout"
    if rc == 4 and _pytest(tests, "", "--collect-only", "-q") == 0:
        rc = 2  # "found no collectors": the mutant broke a test module's import
    if rc in CRASHES:
        return "crashed"
    return "survived" if rc == 0 else "killed" if rc in FAILED else f"exit {rc}"


#: a mutant that mutmut timed out is run alone with a limit of this many times the time its
#: tests take unmutated, and at least ``TIMEOUT_MIN_S``: mutmut's batch, its processes forked
#: from its own (before ``process_isolation = "forkserver"``), timed out mutants whose tests
#: pass alone in seconds (a test's in-process Dask scheduler hung in the fork)
TIMEOUT_FACTOR = 10
TIMEOUT_MIN_S = 60.0


def _timeout_limit(name: str) -> float:
    """The time limit of the mutant ``name``, timed out by mutmut, run alone: its tests
    timed unmutated (``TIMEOUT_FACTOR``, ``TIMEOUT_MIN_S``)."""
    start = time.monotonic()
    _pytest(_tests_for(name), "", "-q")
    return max(TIMEOUT_MIN_S, TIMEOUT_FACTOR * (time.monotonic() - start))


def _save(path: Path, done: dict) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(done, indent=1))
    tmp.replace(path)


def run_alone(names, path: Path, limit=lambda name: ALONE_TIMEOUT_S) -> dict:
    """Run each of the mutants ``names`` not yet in the verdicts file ``path`` alone
    (``_alone``, with the time limit ``limit(name)``), printing and saving each verdict as
    it comes, so that a stopped run keeps the verdicts it has; returns every verdict in the
    file."""
    done = json.loads(path.read_text()) if path.exists() else {}
    for name in names:
        if name in done:
            continue
        done[name] = _alone(name, limit(name))
        print(f"{done[name]:9s} {name}", flush=True)
        _save(path, done)
    return done


#: mutmut's verdicts that ``verify`` runs again alone: a survivor (mutmut's forked batch has
#: been seen to report as surviving a mutant its own tests kill alone), a "segfault", which
#: mutmut gives a child that crashed and also one it killed (SIGKILL) past its CPU limit, and
#: a timeout (its batch has timed out mutants whose tests pass alone: ``TIMEOUT_FACTOR``)
TO_VERIFY = {"survived", "segfault", "timeout"}


def to_verify(status: dict[str, str], files, equiv=()) -> list[str]:
    """The mutants of the modules ``files`` whose verdict in ``status`` ``verify`` checks
    alone, sorted: not those judged equivalent (``equiv``), which are left out of the score
    whatever their verdict."""
    chosen = set(files)
    return sorted(nm for nm, st in status.items()
                  if st in TO_VERIFY and nm not in equiv and module_of(nm) in chosen)


def verify(modules) -> dict:
    """Run each surviving, "segfault" or timed-out mutant of these modules again, alone, in
    a fresh pytest process (a timed-out one with the limit ``_timeout_limit``); the verdicts
    go to ``mutants/verified.json``, which ``score`` reads over mutmut's (``verified``)."""
    files = _selected(modules)  # bad input ends here, before mutmut is asked
    status = results()

    def limit(name):
        return _timeout_limit(name) if status[name] == "timeout" else ALONE_TIMEOUT_S

    return run_alone(to_verify(status, files, equivalents()), VERIFIED, limit)


def verified(status: dict[str, str], alone: dict[str, str]) -> dict[str, str]:
    """mutmut's verdicts ``status`` with those of ``verify``'s mutants run alone (``alone``)
    put in: "killed" when killed, crashed or timed out there, "survived" when every test
    passed there (a timeout of mutmut's batch only), else mutmut's own."""
    def one(nm, st):
        if st not in TO_VERIFY or nm not in alone:
            return st
        return ("killed" if alone[nm] in KILLED_ALONE
                else "survived" if alone[nm] == "survived" else st)

    return {nm: one(nm, st) for nm, st in status.items()}


def sample_killed(status: dict[str, str], files, n: int, seed: int) -> list[str]:
    """``n`` of the mutants of the modules ``files`` that mutmut killed (its verdict
    "killed": timeouts are left out, they would hang alone), drawn at random with ``seed``,
    sorted; all of them when there are fewer."""
    import random

    chosen = set(files)
    killed = [nm for nm, st in sorted(status.items()) if st == "killed" and module_of(nm) in chosen]
    return sorted(random.Random(seed).sample(killed, min(n, len(killed))))


def check_kills(modules, n: int, seed: int) -> dict:
    """Run ``n`` killed mutants of these modules, drawn at random, again alone in a fresh
    pytest process each: a mutant killed in mutmut's forked batch whose tests all pass
    alone is a kill of the batch only (seen, cause unknown).  The verdicts go to
    ``mutants/kills-checked.json``; ``score`` records their count in
    ``mutation/results.json`` and leaves the score itself as mutmut's."""
    files = _selected(modules)
    return run_alone(sample_killed(results(), files, n, seed), KILLS_CHECKED)


def kills_summary(checked: dict[str, str], status: dict[str, str]) -> dict:
    """The count of ``check-kills``' verdicts ``checked`` on mutants mutmut still calls
    killed in ``status``, or has not checked in this run (a module whose score is carried):
    how many were run alone, how many failed there too, and the names of those that did
    not.  A mutant mutmut no longer knows, or now calls otherwise, is left out."""
    now = {nm: v for nm, v in checked.items() if status.get(nm) in ("killed", "not checked")}
    return {"run_alone": len(now),
            "killed_alone": sum(v in KILLED_ALONE for v in now.values()),
            "not_killed_alone": sorted(nm for nm, v in now.items() if v not in KILLED_ALONE)}


def kills_record(previous: dict, fresh: dict[str, str], status: dict[str, str]) -> dict:
    """``results.json``'s ``kills_checked``: every verdict run alone so far (the last
    record's ``verdicts`` and the ``fresh`` ones of ``mutants/kills-checked.json``, which
    is mutmut's scratch folder and starts empty in a new checkout), counted by
    ``kills_summary``; a record of counts only (from before the verdicts were kept) stays
    as ``earlier`` and is added in."""
    verdicts = {**previous.get("verdicts", {}), **fresh}
    earlier = previous.get("earlier")
    if earlier is None and "run_alone" in previous and "verdicts" not in previous:
        earlier = {k: previous[k] for k in ("run_alone", "killed_alone", "not_killed_alone")}
    out = kills_summary(verdicts, status)
    if earlier:
        out = {"run_alone": out["run_alone"] + earlier["run_alone"],
               "killed_alone": out["killed_alone"] + earlier["killed_alone"],
               "not_killed_alone": sorted(out["not_killed_alone"]
                                          + earlier["not_killed_alone"])}
    return {**out, "earlier": earlier, "verdicts": dict(sorted(verdicts.items()))}


def survivors(modules) -> None:
    files = set(_selected(modules))
    status = results()
    equiv = equivalents()
    for name, st in sorted(status.items()):
        if st in SURVIVED and name not in equiv and module_of(name) in files:
            print(diff(name))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("run", help="run mutmut on these core modules (default: all)")
    p.add_argument("modules", nargs="*", help="module files or package folders")
    p.add_argument("--max-children", type=int, help="parallel test processes (default: cores)")
    p.add_argument("--again", action="store_true",
                   help="only the mutants not yet killed (after adding tests)")
    p.add_argument("--rest", action="store_true",
                   help="only the mutants not run yet (to resume a stopped run)")
    sub.add_parser("score", help="classify the results and write mutation/results.json")
    p = sub.add_parser("verify",
                       help="run each survivor and 'segfault' of these modules again alone")
    p.add_argument("modules", nargs="*")
    p = sub.add_parser("survivors", help="print the surviving non-equivalent mutants")
    p.add_argument("modules", nargs="*")
    p = sub.add_parser("check-kills",
                       help="run killed mutants drawn at random again alone, one process each")
    p.add_argument("modules", nargs="*")
    p.add_argument("--sample", type=int, default=20, help="how many (default 20)")
    p.add_argument("--seed", type=int, default=0, help="seed of the draw (default 0)")
    args = parser.parse_args(argv)
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _command(args)
    except (KeyboardInterrupt, _Terminated) as exc:
        # the child pytest or mutmut is killed on the way out, with its own children
        # (_call); each verdict run alone is saved as it comes
        print(f"mutation: {'interrupted' if isinstance(exc, KeyboardInterrupt) else 'terminated'}"
              "; the verdicts so far are kept", file=sys.stderr)
        return 130 if isinstance(exc, KeyboardInterrupt) else 143
    finally:
        signal.signal(signal.SIGTERM, previous)


class _Terminated(Exception):
    """SIGTERM, raised where the script is (``main`` ends on it with status 143)."""


def _terminated(signum, frame):
    raise _Terminated()


def _command(args) -> int:
    if args.command == "run":
        if args.again and args.rest:
            _fail("--again and --rest are two different selections: give one")
        return run(args.modules, args.max_children, args.again, args.rest)
    if args.command == "verify":
        verify(args.modules)
        return 0
    if args.command == "check-kills":
        if args.sample < 1:
            _fail(f"--sample must be at least 1, not {args.sample}")
        done = check_kills(args.modules, args.sample, args.seed)
        print(f"{sum(v in KILLED_ALONE for v in done.values())} of {len(done)} killed mutants "
              "run alone were killed there too")
        return 0
    if args.command == "survivors":
        survivors(args.modules)
        return 0
    out = score()
    for path, m in out["modules"].items():
        pct = "not run" if m["surviving_pct"] is None else f"{m['surviving_pct']:.1f} %"
        print(f"{path:45s} {m['total']:6d} mutants {m['survived']:5d} surviving "
              f"{m['equivalent']:4d} equivalent  {pct}")
    share = "-" if out["surviving_pct"] is None else f"{out['surviving_pct']:.1f} %"
    print(f"{out['complete_modules']}/{out['core_modules']} modules run in full: "
          f"{out['survived']} of {out['mutants'] - out['equivalent']} non-equivalent mutants "
          f"survive ({share})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
