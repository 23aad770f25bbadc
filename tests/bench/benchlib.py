"""Shared plumbing of the benchmark's case scripts (standard library only, so a case runs
even when the peers' venv could not be made).

A case writes long-format rows (case,dataset,method,size,noise,metric,value,unit) to
$BENCH_OUT/cases/<case>.csv and a note to $BENCH_OUT/notes/<case>.md; make_report.py merges
them.  Everything here fails soft: a missing tool or a failing run becomes a "skipped: why"
line in the note, never an exception that stops the other cases.
"""
import csv
import json
import math
import os
import pathlib
import re
import subprocess
import sys
import time

HEADER = ["case", "dataset", "method", "size", "noise", "metric", "value", "unit"]


class Env:
    """The variables run_bench.sh hands every case script."""

    def __init__(self):
        self.quick = os.environ.get("BENCH_QUICK", "0") == "1"
        self.out = pathlib.Path(os.environ.get("BENCH_OUT", "build/bench"))
        self.py = os.environ.get("BENCH_PY", "python3")
        self.build = pathlib.Path(os.environ.get("BUILD_DIR", "build"))
        self.root = pathlib.Path(os.environ.get("ROOT", "."))
        self.here = self.root / "tests" / "bench"
        self.impasto = self.build / "bin" / "impasto"
        self.raw = self.out / "raw"
        for d in (self.out / "cases", self.out / "notes", self.raw):
            d.mkdir(parents=True, exist_ok=True)

    def shared_data(self):
        """../shared/data next to the project root (optional, data/README.md)."""
        d = (self.root / ".." / "shared" / "data").resolve()
        return d if d.is_dir() else None

    def py_has(self, module):
        """Whether BENCH_PY can import `module` (numpy is needed by every Python peer)."""
        r = subprocess.run([self.py, "-c", f"import {module}"], capture_output=True)
        return r.returncode == 0


class Case:
    """Rows and note lines of one case, written atomically at the end (or on every flush,
    so a case killed half-way still leaves what it measured)."""

    def __init__(self, env, name, title):
        self.env, self.name, self.title = env, name, title
        self.rows, self.lines, self.skips = [], [], []
        self.t0 = self.t_last = time.monotonic()

    def progress(self, text):
        """One line per step, with the seconds since the case started and since the previous
        line (what the last step cost): where a slow run spends its time."""
        now = time.monotonic()
        print(f"bench: [{self.name} {now - self.t0:6.1f} s, previous step took {now - self.t_last:5.1f} s] "
              f"{text}", flush=True)
        self.t_last = now

    def add(self, dataset, method, size, noise, metric, value, unit):
        if value is None:
            return
        try:
            v = float(value)
        except (TypeError, ValueError):
            return
        if not math.isfinite(v):  # make_report drops them anyway; say so once
            self.skip(f"{dataset} {method} {metric} was not finite")
            return
        self.rows.append([self.name, dataset, method, size, noise, metric, repr(v), unit])

    def value(self, dataset, method, metric, size=None, noise=None):
        for r in self.rows:
            if (r[1], r[2], r[5]) == (dataset, method, metric) and \
               (size is None or r[3] == size) and (noise is None or r[4] == noise):
                return float(r[6])
        return None

    def _relative(self, text):
        # Committed reports carry no absolute paths of this machine: paths are shown
        # relative to the project root.
        root = str(self.env.root.resolve())
        return str(text).replace(root + "/", "").replace(root, ".")

    def say(self, text):
        self.lines.append(self._relative(text))

    def skip(self, why):
        why = self._relative(why)
        self.skips.append(why)
        self.progress("skipped: " + why)

    def flush(self):
        cases = self.env.out / "cases" / f"{self.name}.csv"
        tmp = cases.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            w = csv.writer(f)
            w.writerow(HEADER)
            w.writerows(self.rows)
        tmp.replace(cases)
        note = [f"\n## {self.title}\n"]
        note += self.lines
        if self.skips:
            note.append("")
            note += [f"- skipped: {s}" for s in self.skips]
        md = self.env.out / "notes" / f"{self.name}.md"
        tmp = md.with_suffix(".md.tmp")
        tmp.write_text("\n".join(note) + "\n")
        tmp.replace(md)


class Run:
    """Result of run_timed: exit status, wall seconds, peak resident memory (MiB)."""

    def __init__(self, rc, wall_s, max_rss_mib, stdout, stderr):
        self.rc, self.wall_s, self.max_rss_mib = rc, wall_s, max_rss_mib
        self.stdout, self.stderr = stdout, stderr

    def ok(self):
        return self.rc == 0

    def why(self):
        tail = (self.stderr or self.stdout or "").strip().splitlines()
        return f"exit {self.rc}: " + (tail[-1] if tail else "no output")


def run_timed(cmd, log_path, timeout_s=3600, env=None):
    """Runs `cmd` under GNU time -v (peak RSS) and a wall clock; stdout+stderr go to log_path."""
    log_path = pathlib.Path(log_path)
    tv = log_path.with_suffix(".time")
    wrapped = cmd
    if os.path.exists("/usr/bin/time"):
        wrapped = ["/usr/bin/time", "-v", "-o", str(tv)] + [str(c) for c in cmd]
    t0 = time.monotonic()
    try:
        p = subprocess.run([str(c) for c in wrapped], capture_output=True, text=True,
                           timeout=timeout_s, env=env)
        rc, out, err = p.returncode, p.stdout, p.stderr
    except subprocess.TimeoutExpired:
        rc, out, err = 124, "", f"timed out after {timeout_s} s"
    except OSError as e:
        rc, out, err = 127, "", str(e)
    wall = time.monotonic() - t0
    log_path.write_text(" ".join(str(c) for c in cmd) + "\n--- stdout\n" + (out or "") +
                        "\n--- stderr\n" + (err or ""))
    rss = None
    if tv.exists():
        m = re.search(r"Maximum resident set size \(kbytes\): (\d+)", tv.read_text())
        if m:
            rss = int(m.group(1)) / 1024.0
        # GNU time's own elapsed line is the child's wall time without our fork overhead.
        m = re.search(r"Elapsed \(wall clock\) time \(h:mm:ss or m:ss\): ([\d:.]+)",
                      tv.read_text())
        if m:
            parts = [float(x) for x in m.group(1).split(":")]
            secs = 0.0
            for x in parts:
                secs = secs * 60 + x
            if secs > 0:
                wall = secs
    return Run(rc, wall, rss, out, err)


def help_text(cmd):
    """`cmd --help` output, "" when the tool is missing or fails.  For `impasto SUB`, ""
    also when SUB is not one of the binary's subcommands (CLI11 would print the main help)."""
    if len(cmd) == 2 and pathlib.Path(str(cmd[0])).name == "impasto":
        try:
            p = subprocess.run([str(cmd[0]), "--help"], capture_output=True, text=True,
                               timeout=60)
        except (OSError, subprocess.TimeoutExpired):
            return ""
        listed = re.search(r"^\s+" + re.escape(str(cmd[1])) + r"\s", p.stdout, re.M)
        if p.returncode != 0 or not listed:
            return ""
    try:
        p = subprocess.run([str(c) for c in cmd] + ["--help"], capture_output=True, text=True,
                           timeout=60)
        return p.stdout + p.stderr if p.returncode == 0 else ""
    except (OSError, subprocess.TimeoutExpired):
        return ""


def flatten(obj, prefix=""):
    """{"a": {"b": 1}} -> {"a.b": 1.0}: numeric leaves only."""
    out = {}
    if isinstance(obj, dict):
        for k, v in obj.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            out.update(flatten(v, f"{prefix}{i}."))
    elif isinstance(obj, (int, float)) and not isinstance(obj, bool):
        out[prefix[:-1]] = float(obj)
    return out


def load_json(path):
    try:
        return json.loads(pathlib.Path(path).read_text())
    except (OSError, ValueError):
        return None


def median(xs):
    s = sorted(xs)
    n = len(s)
    if n == 0:
        return None
    return s[n // 2] if n % 2 else 0.5 * (s[n // 2 - 1] + s[n // 2])


def fmt(v, digits=2):
    return "n/a" if v is None else f"{v:.{digits}f}"


def run_case(name, title, *steps):
    """The main of a case script: an Env and a Case, each step(env, case) in order, the rows
    and note flushed however a step ends; any unexpected exception is reported, never
    propagated, so the next case still runs (issue item 6: fail soft).  Always exits 0."""
    env = Env()
    case = Case(env, name, title)
    try:
        for step in steps:
            step(env, case)
    except Exception as e:  # noqa: BLE001 — deliberately broad: a case must not stop the run
        print(f"bench: case {name} failed unexpectedly: {type(e).__name__}: {e}", file=sys.stderr)
        case.skip(f"case stopped early: {type(e).__name__}: {e}")
    finally:
        case.flush()
        case.progress("done")
    return 0
