#!/usr/bin/env python3
"""Mutation testing of the booth's safety-critical code (./booth mutate).

How strong is the suite?  Apply one plausible bug at a time (mutants.py), rebuild only what
it touches, run only the test programs that judge it, and count the bugs some test caught.
The mutations run on a private copy of the source tree in BUILD/mutate/src with its own
build folder, so the working tree and its build are never touched; the copy is refreshed
from the working tree (tracked and untracked, not ignored) at every start, and only files
that changed are rewritten, so rebuilds stay incremental.

Verdicts: killed (a test program failed or timed out), survived (all passed: a missing
test), stillborn (the mutant does not compile: not counted), equivalent (stated in
mutants.py with the reason no test can observe it: not run, not counted).  Kill ratio = killed /
(killed + survived).  Exits 1 when it is below --min-kill, 2 on a broken baseline.
"""
import argparse
import filecmp
import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
sys.path.insert(0, str(HERE))
from mutants import MUTANTS, SUITES  # noqa: E402

BUILD_TIMEOUT_S = 900
TEST_TIMEOUT_S = 300


def log(msg):
    print(f"mutate: {msg}", flush=True)


def sync_tree(dest: Path):
    """Copies the working tree's files (not ignored ones) into dest, rewriting only those
    whose content differs, and removes files that are no longer there."""
    out = subprocess.run(["git", "ls-files", "-co", "--exclude-standard", "-z"], cwd=ROOT,
                         check=True, capture_output=True).stdout
    files = [f for f in out.decode().split("\0") if f]
    wanted = set()
    for rel in files:
        src = ROOT / rel
        if not src.is_file():
            continue  # deleted in the working tree, or a submodule
        wanted.add(rel)
        dst = dest / rel
        if dst.is_file() and filecmp.cmp(src, dst, shallow=False):
            continue
        dst.parent.mkdir(parents=True, exist_ok=True)
        # A fresh mtime, not the source's: ninja must see the copy as newer than the objects
        # built from the previous copy, whatever the working tree's file times are.
        shutil.copy(src, dst)
    for path in dest.rglob("*"):
        if path.is_file() and str(path.relative_to(dest)) not in wanted:
            path.unlink()
    # ../shared beside the checkout holds the test data some tests read.
    shared = ROOT.parent / "shared"
    link = dest.parent / "shared"
    if shared.exists() and not link.exists():
        link.symlink_to(shared)


def configure(src: Path, build: Path):
    # Warnings are not errors here: a mutant that leaves a variable unused is still a bug
    # the tests should catch, not one the compiler refuses.
    subprocess.run(["cmake", "-S", str(src), "-B", str(build), "-G", "Ninja",
                    "-DCMAKE_BUILD_TYPE=Release", "-DIMPASTO_WITH_FIRMWARE=OFF",
                    "-DIMPASTO_WERROR=OFF"],
                   check=True, stdout=subprocess.DEVNULL)


def build_targets(build: Path, targets, jobs, timeout_s=BUILD_TIMEOUT_S):
    r = subprocess.run(["ninja", "-C", str(build), f"-j{jobs}", *targets], capture_output=True,
                       text=True, timeout=timeout_s)
    return r.returncode == 0, r.stdout[-3000:] + r.stderr[-3000:]


def run_suite(build: Path, suite):
    """Runs the suite's programs, cheapest first; returns (passed, what failed)."""
    for prog in SUITES[suite]["run"]:
        exe = build / "tests" / prog
        try:
            r = subprocess.run([str(exe), "--gtest_brief=1"], capture_output=True, text=True,
                               timeout=TEST_TIMEOUT_S, cwd=build)
        except subprocess.TimeoutExpired:
            return False, f"{prog}: timed out after {TEST_TIMEOUT_S} s"
        if r.returncode != 0:
            failed = [l.split("]", 1)[1].split(" (")[0].strip() for l in r.stdout.splitlines()
                      if l.startswith("[  FAILED  ]") and "," not in l and "listed below" not in l]
            return False, f"{prog}: " + (", ".join(sorted(set(failed))[:3]) or f"exit {r.returncode}")
    return True, ""


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build-dir", default=os.environ.get("IMPASTO_BUILD_DIR", "build"))
    ap.add_argument("--only", default="", help="comma-separated mutant ids")
    ap.add_argument("--suite", default="", help="comma-separated suites: only the mutants they judge")
    ap.add_argument("--list", action="store_true", help="list the mutants and exit")
    ap.add_argument("--min-kill", type=float, default=0.90)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 2)
    args = ap.parse_args()

    chosen = MUTANTS
    if args.only:
        ids = set(args.only.split(","))
        unknown = ids - {m["id"] for m in MUTANTS}
        if unknown:
            sys.exit(f"mutate: no mutant named {', '.join(sorted(unknown))} (--list shows them)")
        chosen = [m for m in MUTANTS if m["id"] in ids]
    if args.suite:
        wanted = set(args.suite.split(","))
        if wanted - set(SUITES):
            sys.exit(f"mutate: no suite {', '.join(sorted(wanted - set(SUITES)))}; "
                     f"suites: {', '.join(SUITES)}")
        chosen = [m for m in chosen if m["suite"] in wanted]
    if args.list:
        for m in chosen:
            print(f"{m['id']:28} {m['file']:32} {m['why']}")
        return 0

    work = (ROOT / args.build_dir).resolve() / "mutate"
    src, build = work / "src", work / "build"
    src.mkdir(parents=True, exist_ok=True)
    log(f"copying the working tree to {src}")
    sync_tree(src)
    # Every mutant's snippet must be found exactly once, or the list is out of date.
    for m in chosen:
        n = (src / m["file"]).read_text().count(m["find"])
        if n != 1:
            sys.exit(f"mutate: {m['id']}: its snippet occurs {n} times in {m['file']} "
                     "(expected once): update tests/mutate/mutants.py")
    configure(src, build)

    suites = sorted({m["suite"] for m in chosen})
    targets = sorted({t for s in suites for t in SUITES[s]["targets"]})
    log(f"baseline: building {' '.join(targets)}")
    # The first build of the copy is a full one (the daemon's suite needs most libraries).
    ok, out = build_targets(build, targets, args.jobs, timeout_s=None)
    if not ok:
        print(out)
        log("the unmutated tree does not build")
        return 2
    for s in suites:
        passed, what = run_suite(build, s)
        if not passed:
            log(f"baseline suite {s} fails without any mutation: {what}")
            return 2

    results = []
    for i, m in enumerate(chosen, 1):
        if m.get("equivalent"):
            results.append(dict(m, verdict="equivalent", detail=m["equivalent"], seconds=0))
            log(f"[{i}/{len(chosen)}] {m['id']}: EQUIVALENT (not run: {m['equivalent']})")
            continue
        path = src / m["file"]
        original = path.read_text()
        t0 = time.monotonic()
        path.write_text(original.replace(m["find"], m["replace"], 1))
        try:
            built, _ = build_targets(build, SUITES[m["suite"]]["targets"], args.jobs)
            if not built:
                verdict, detail = "stillborn", "does not compile"
            else:
                passed, detail = run_suite(build, m["suite"])
                verdict = "survived" if passed else "killed"
        finally:
            path.write_text(original)
        dt = time.monotonic() - t0
        results.append(dict(m, verdict=verdict, detail=detail, seconds=round(dt, 1)))
        log(f"[{i}/{len(chosen)}] {m['id']}: {verdict.upper()} {detail} ({dt:.0f} s)")
    # Leave the copy's build matching the unmutated sources.
    build_targets(build, targets, args.jobs)

    killed = sum(r["verdict"] == "killed" for r in results)
    survived = [r for r in results if r["verdict"] == "survived"]
    counted = killed + len(survived)
    ratio = killed / counted if counted else 1.0
    lines = ["# Mutation testing", "",
             f"{time.strftime('%Y-%m-%d')}: {len(results)} mutants, killed {killed}, "
             f"survived {len(survived)}, stillborn "
             f"{sum(r['verdict'] == 'stillborn' for r in results)}, equivalent "
             f"{sum(r['verdict'] == 'equivalent' for r in results)}; "
             f"kill ratio {100 * ratio:.1f} % (required {100 * args.min_kill:.0f} %)", "",
             "| mutant | file | verdict | caught by | the bug |", "|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['id']} | {r['file']} | {r['verdict']} | {r['detail']} | {r['why']} |")
    report = "\n".join(lines) + "\n"
    (work / "report.md").write_text(report)
    (work / "report.json").write_text(json.dumps(results, indent=1))
    print()
    print(report)
    for r in survived:
        print(f"SURVIVED {r['id']}: {r['why']} ({r['file']})")
    log(f"kill ratio {100 * ratio:.1f} % ({killed}/{counted}); report in {work / 'report.md'}")
    return 0 if ratio >= args.min_kill else 1


if __name__ == "__main__":
    sys.exit(main())
