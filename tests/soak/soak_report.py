"""The soak's end-of-run checks over what the booth left (tests/soak/README.md "Checks and the
summary"): each job's one outcome, its frames and archive, partial files, the dose ledger
against the controller's counters, and the summary lines."""
import os
import shutil

import booth_state
import faults

AFFECT_TAIL_S = 2.0  # a fault's reach: jobs claimed until this long after it ended


def job_runs(soak):
    """Per job, its runs as (claimed, ended) unix ms from the journal; ended None while it
    runs (or the daemon died during it, until the restart files it interrupted)."""
    runs = {}
    for e in soak.journal():
        name = soak._job_of(e)
        if name not in soak.jobs:
            continue
        t = booth_state.utc_ms(e.get("t", ""))
        ev = e.get("event")
        if ev == "claimed":
            runs.setdefault(name, []).append([t, None])
        elif ev in ("done", "failed", "interrupted") and runs.get(name) and runs[name][-1][1] is None:
            runs[name][-1][1] = t
    return runs


def mark_reach(soak, plan):
    """A fault reaches the jobs that ran at any time from its start to AFFECT_TAIL_S after
    its end (a restart, a latch and the operator's clear come after the fault itself)."""
    runs = job_runs(soak)
    for f in plan:
        if f.t_end is None:
            continue
        hi = f.unix_ms_end + AFFECT_TAIL_S * 1000
        for name, rs in runs.items():
            if any(c <= hi and (e is None or e >= f.unix_ms_start) for c, e in rs):
                f.affected.add(name)


def keep_evidence(soak):
    """The output disk goes with its tmpfs: its ledger and a listing stay in the work folder."""
    if os.path.exists(soak.ledger_path):
        shutil.copy(soak.ledger_path, os.path.join(soak.work, "dose.jsonl"))
    with open(os.path.join(soak.work, "output-files.txt"), "w") as fh:
        for dirpath, _dirs, files in sorted(os.walk(soak.output)):
            for f in sorted(files):
                p = os.path.join(dirpath, f)
                fh.write(f"{os.path.getsize(p):10d} {os.path.relpath(p, soak.output)}\n")


def outcomes(soak):
    """Each submitted job's one terminal state, or why it has none."""
    interrupted = {soak._job_of(e) for e in soak.journal() if e.get("event") == "interrupted"}
    out = {}
    for name in soak.job_order:
        where = booth_state.job_files(soak.spool, name)
        result = None
        if where in (["done"], ["failed"]):
            result = booth_state.read_json(os.path.join(soak.spool, where[0], name + ".result.json"))
        if where == ["done"] and result is not None:
            resumed = name in interrupted or bool(result.get("frames_reused"))
            out[name] = (faults.RESUMED if resumed else faults.DONE, result)
        elif where == ["failed"] and result is not None:
            out[name] = (faults.FAILED, result)
        elif not where:
            out[name] = ("vanished", None)
        elif where == ["refused"]:
            why = booth_state.read_json(refusal_result(soak, name)) or {}
            out[name] = ((why.get("error") or {}).get("message", "refused"), None)
        elif len(where) > 1:
            out[name] = ("filed twice: " + ", ".join(where), None)
        else:
            out[name] = ("left in " + where[0], None)
    return out


def refusal_result(soak, name):
    failed = os.path.join(soak.spool, "failed")
    for f in sorted(os.listdir(failed)):
        if f.startswith(name + ".refused-") and f.endswith(".result.json"):
            return os.path.join(failed, f)
    return ""


def report(soak, plan):
    mark_reach(soak, plan)
    results = outcomes(soak)
    counts = {k: 0 for k in (faults.DONE, faults.FAILED, faults.RESUMED)}
    lost_jobs, unexpected, frames_lost, frames_dup, archives_missing, frame_problems = [], [], 0, 0, 0, []
    for name, (outcome, result) in results.items():
        if outcome not in counts:
            lost_jobs.append(f"{name}: {outcome}")
            continue
        counts[outcome] += 1
        allowed = set()
        for f in plan:
            if name in f.affected and f.note != "skipped":
                allowed |= faults.KINDS[f.kind][1]
        if outcome not in (allowed or {faults.DONE}):
            why = (result.get("error") or {}).get("message", "") if outcome == faults.FAILED else ""
            hit = [f.kind for f in plan if name in f.affected]
            unexpected.append(f"{name}: {outcome} (faults in reach: {', '.join(hit) or 'none'}) {why}")
        if outcome == faults.FAILED:
            continue
        lost, dup, problems = booth_state.check_frames(soak.output, name, soak.jobs[name]["lamps"])
        frames_lost += lost
        frames_dup += dup
        frame_problems += problems
        archive = result.get("archive")
        if not archive or not os.path.isfile(os.path.join(soak.work, archive)):
            archives_missing += 1
            frame_problems.append(f"{name}: archive {archive!r} missing")
        elif not os.path.isfile(os.path.join(os.path.dirname(os.path.join(soak.work, archive)), "preview.png")):
            archives_missing += 1
            frame_problems.append(f"{name}: preview.png missing beside {archive}")
    partial = booth_state.partial_files([soak.output, soak.spool])
    keep_evidence(soak)
    ledger = booth_state.Ledger(soak.ledger_path)
    charged = ledger.per_lamp_ms(booth_state.now_unix_ms())
    under = []
    dose_lines = []
    for lamp in range(9):
        ctrl = soak.dose_after[lamp] - soak.dose_before[lamp]
        led = charged.get(lamp, 0.0)
        dose_lines.append(f"lamp {lamp}: ledger {led:.0f} ms, controller {ctrl} ms")
        # 1 ms: the controller counts whole ms (its remainder carried in us).
        if led + 1.0 < ctrl:
            under.append(f"lamp {lamp} ({soak.lamp_names[lamp]}): ledger {led:.1f} ms < controller {ctrl} ms")
    if ledger.closed_twice():
        soak.finding(f"dose.jsonl: exposures closed twice: {ledger.closed_twice()[:10]}")
    injected = [f for f in plan if f.note and f.note != "skipped"]
    # A kill -9 leaves at most the one lamp lit then open; the restart closes it.  More
    # closed that way means a running daemon left exposures open (over-counts).
    restart_closed = sum(1 for offs in ledger.offs.values() for o in offs if o.get("closed_by"))
    kills = sum(1 for f in injected if f.kind == "kill9")
    per_kind = {}
    for f in injected:
        per_kind[f.kind] = per_kind.get(f.kind, 0) + 1
    skipped = sorted({f.kind for f in plan if f.note == "skipped"})
    lines = [
        f"jobs: done {counts[faults.DONE]}, failed {counts[faults.FAILED]}, "
        f"interrupted-and-resumed {counts[faults.RESUMED]}",
        f"faults injected: {len(injected)} (" + ", ".join(f"{k} {n}" for k, n in sorted(per_kind.items())) + ")",
        f"frames lost: {frames_lost}",
        f"frames duplicated: {frames_dup}",
        f"lamps left on after a fault: {len(soak.lamps_left_on)}",
        f"partial files: {len(partial)}",
        "dose ledger vs controller counters: " + ("over-count only" if not under else
                                                   f"UNDER-COUNT on {len(under)} lamp(s)"),
        f"panel max heartbeat gap: {soak.poller.max_gap_ms:.0f} ms",
        f"ledger exposures left open by a clean stop: {len(soak.left_open)} (over-counts)",
        f"ledger exposures closed by a restart: {restart_closed} (kill -9: at most {kills})",
        f"jobs lost or filed twice: {len(lost_jobs)}",
        f"archives missing: {archives_missing}",
        f"unexpected outcomes: {len(unexpected)}",
        f"findings: {len(soak.findings)}",
    ]
    details = []
    if skipped:
        details.append("skipped kinds: " + ", ".join(skipped) +
                       (" (disk_full needs root for its own tmpfs)" if "disk_full" in skipped else ""))
    details += [f"  {x}" for x in lost_jobs + frame_problems + soak.lamps_left_on + partial + under]
    details += [f"  unexpected: {x}" for x in unexpected]
    details += [f"  left open: {x}" for x in soak.left_open]
    details += [f"  finding: {x}" for x in soak.findings]
    details.append(f"operator: {soak.clears} clear(s), {soak.resumes} resume(s); daemon started "
                   f"{soak.daemon.starts} time(s); panel reads {soak.poller.reads}, "
                   f"failed {soak.poller.failures}")
    details.append("dose: " + "; ".join(dose_lines))
    with open(os.path.join(soak.work, "faults.log"), "w") as fh:
        for f in plan:
            fh.write(f"{f.describe()}: {f.note}; dark after {f.dark_ms} ms; jobs in reach "
                     f"{sorted(f.affected)}\n")
    fatal = (frames_lost or frames_dup or soak.lamps_left_on or partial or under or lost_jobs
             or archives_missing or soak.findings)
    return lines, details, 1 if fatal else 0
