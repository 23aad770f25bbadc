#!/usr/bin/env python3
"""`./booth soak`: the real impastod, impasto-fw-sim and the closed-loop simulated camera on
loopback, N jobs, faults injected at seeded moments of the jobs' progress, and checks made
from outside the daemon after every fault and at the end (tests/soak/README.md).

Usage: python3 tests/soak/soak.py --build-dir DIR [--jobs N] [--seed S] [--faults LIST]
       [--size WxH] [--work DIR] [--keep] [--verbose]
Exit 0: nothing lost; 1: a loss figure is not zero (or a finding the summary names);
2: bad usage; 3: the booth could not be set up.
"""
import argparse
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import booth_procs  # noqa: E402
import booth_setup  # noqa: E402
import booth_state  # noqa: E402
import faults  # noqa: E402
import panel  # noqa: E402
import soak_report  # noqa: E402

DARK_BOUND_S = 2.0        # every lamp dark within this of a fault (unless a job lit it since)
WINDOW_JOBS = 3           # jobs submitted and not yet filed at once
DOOR_LINE = 17            # host door switch on the fake GPIO chip, active low


class Fault:
    def __init__(self, index, kind, job, frames, delay_ms, seed):
        self.index, self.kind, self.job, self.frames, self.delay_ms = index, kind, job, frames, delay_ms
        self.rng = random.Random(seed)
        self.note = ""
        self.t_start = self.t_end = None
        self.unix_ms_start = self.unix_ms_end = 0
        self.affected = set()
        self.dark_ms = None

    def describe(self):
        return (f"fault {self.index + 1} {self.kind} at job {self.job} "
                f"frame {self.frames} +{self.delay_ms} ms")


def make_plan(rng, kinds, jobs):
    """Every chosen kind at least once, then more at random up to one per job; each aimed at a
    job (in job order) and a point of its capture (frames saved so far, plus a delay)."""
    chosen = list(kinds)
    rng.shuffle(chosen)
    while len(chosen) < jobs:
        chosen.append(rng.choice(kinds))
    targets = sorted(rng.randrange(jobs) for _ in chosen)
    return [Fault(i, k, t, rng.randrange(0, 9), rng.randrange(0, 150), rng.randrange(1 << 30))
            for i, (k, t) in enumerate(zip(chosen, targets))]


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Soak:
    def __init__(self, args):
        self.args = args
        self.bin = os.path.join(os.path.abspath(args.build_dir), "bin")
        self.impasto = os.path.join(self.bin, "impasto")
        self.work = os.path.abspath(args.work or os.path.join(args.build_dir, "soak"))
        self.spool = os.path.join(self.work, "spool")
        self.disk_root = os.path.join(self.work, "disk")
        self.output = os.path.join(self.disk_root, "output")
        self.gpio = os.path.join(self.work, "gpio")
        self.journal_path = os.path.join(self.spool, "journal.jsonl")
        self.ledger_path = os.path.join(self.output, "dose.jsonl")
        self.frame_timeout_ms = 1500
        self.small_disk = False
        self.findings = []
        self.lamps_left_on = []
        self.left_open = []  # ledger exposures open after a clean stop (over-counts)
        self.clears = self.resumes = 0
        self.jobs = {}  # name -> {"lamps": [...], "artwork": ...}
        self.job_order = []
        self._journal_cache = (None, [])
        self.sim = self.relay = self.daemon = self.poller = None

    # --- logging -----------------------------------------------------------------------
    def log(self, msg):
        line = f"[{time.strftime('%H:%M:%S')}] {msg}"
        with open(os.path.join(self.work, "logs", "soak.log"), "a") as f:
            f.write(line + "\n")
        if self.args.verbose:
            print(line, flush=True)

    def finding(self, msg):
        self.findings.append(msg)
        self.log("FINDING: " + msg)

    # --- the booth ---------------------------------------------------------------------
    def prepare(self):
        if os.path.exists(self.work):
            self.unmount_disk()
            shutil.rmtree(self.work)
        os.makedirs(os.path.join(self.work, "logs"))
        self.lamp_names = booth_setup.build_booth(self.impasto, self.work, self.args.size, 1)
        os.makedirs(self.disk_root)
        if os.geteuid() == 0:
            # A small filesystem of the soak's own for the outputs, so "disk full" fills only it.
            # Sized for the run: the outputs stay (about 0.7 MB a job at 160x120), and a disk
            # the jobs themselves fill would fail every later job for want of room, which is
            # the daemon being right, not a fault the soak injected.
            size_mb = 160 + 2 * self.args.jobs
            rc = subprocess.call(["mount", "-t", "tmpfs", "-o", f"size={size_mb}m", "soak-output",
                                  self.disk_root], stderr=subprocess.DEVNULL)
            self.small_disk = rc == 0
        os.makedirs(self.output)
        os.makedirs(self.gpio)
        self.set_gpio_door(False)
        self.sim = booth_procs.FwSim(os.path.join(self.bin, "impasto-fw-sim"), self.work)
        self.sim.start()
        self.dose_before = booth_procs.read_controller_dose(self.impasto, self.sim.link,
                                                            os.path.join(self.work, "logs", "rig_dose.log"))
        self.relay = booth_procs.CameraRelay(os.path.join(self.work, "camera-control.sock"), self.sim.control)
        config = {
            "rig": "unix:" + self.sim.link,
            "camera": "sim:" + os.path.join(self.work, "camera") + "?control=" + self.relay.path,
            "calibration": os.path.join(self.work, "bundles"),
            "spool": self.spool, "output": self.output,
            "modbus": {"address": "127.0.0.1", "port": free_port()},
            "lamps": {"default": {"settle_ms": self.args.settle_ms, "exposure_ms": self.args.exposure_ms}},
            "heartbeat_ms": 100, "poll_ms": 50, "rig_max_attempts": 3, "estimator_threads": 1,
            "frame_timeout_ms": self.frame_timeout_ms, "min_free_mb": 1, "fault_latch_after": 2,
            "gpio": {"chip": "fake:" + self.gpio, "poll_ms": 5,
                     "door": {"line": DOOR_LINE, "active_low": True, "debounce_ms": 20, "open_limit_s": 60}},
        }
        self.daemon = booth_procs.Daemon(os.path.join(self.bin, "impastod"), self.work, config)
        self.poller = panel.PanelPoller(self.daemon.port)
        self.poller.start()
        self.start_daemon()

    def unmount_disk(self):
        if os.path.ismount(self.disk_root):
            subprocess.call(["umount", self.disk_root])

    def set_gpio_door(self, open_):
        tmp = os.path.join(self.gpio, ".door.tmp")
        with open(tmp, "w") as f:
            f.write("0\n" if open_ else "1\n")  # active low: the open door pulls the line low
        os.rename(tmp, os.path.join(self.gpio, str(DOOR_LINE)))

    def stop_daemon(self, what):
        """SIGTERM, as a person or systemd stops it: exit 0 and no exposure left open in the
        ledger (docs/daemon.md: every lamp off, the capturing job failed `stopped`)."""
        self.poller.pause()
        rc = self.daemon.terminate()
        if rc != 0:
            self.finding(f"impastod exited {rc} on SIGTERM {what} (docs/daemon.md: exit 0)")
        # Open after a clean stop: charged up to the next start (an over-count, allowed), but
        # the ledger then says "lamp may be lit" of a dark lamp.
        for r in booth_state.Ledger(self.ledger_path).open_exposures():
            note = (f"exposure {r.get('id')} (job {r.get('job')}, lamp {r.get('lamp')}, on at {r.get('t')}) "
                    f"still open after impastod stopped cleanly {what}")
            if note not in self.left_open:
                self.left_open.append(note)
                self.log("LEDGER: " + note)
        return rc

    def start_daemon(self):
        self.daemon.start()
        self.poller.resume()

    def stop_all(self):
        if self.poller:
            self.poller.stop()
        if self.daemon and self.daemon.proc.running():
            self.daemon.terminate()
        if self.sim and self.sim.proc.running():
            self.sim.proc.signal(15)
            if self.sim.proc.wait(5) is None:
                self.sim.proc.kill()
        if self.relay:
            self.relay.close()

    # --- what the booth shows ------------------------------------------------------------
    def journal(self):
        try:
            st = os.stat(self.journal_path)
            key = (st.st_size, st.st_mtime_ns)
        except FileNotFoundError:
            return []
        if self._journal_cache[0] != key:
            self._journal_cache = (key, booth_state.read_jsonl(self.journal_path))
        return self._journal_cache[1]

    def count_events(self, event):
        return sum(1 for e in self.journal() if e.get("event") == event)

    @staticmethod
    def _job_of(e):
        return e.get("job") or (e.get("job_file") or "")[:-5] or None

    def progress(self):
        """Per job: claimed (bool) and frames saved over all its runs."""
        out = {}
        for e in self.journal():
            name = self._job_of(e)
            if name not in self.jobs:
                continue
            p = out.setdefault(name, {"claimed": False, "frames": 0})
            if e.get("event") == "claimed":
                p["claimed"] = True
            elif e.get("event") == "frame_saved":
                p["frames"] += 1
        return out

    def filed(self, name):
        """done/failed once both the result and the job file are there, as the fixture waits;
        "refused" when only a refusal is left of it (nothing more will happen to it)."""
        for sub in ("done", "failed"):
            if (os.path.exists(os.path.join(self.spool, sub, name + ".result.json"))
                    and os.path.exists(os.path.join(self.spool, sub, name + ".json"))):
                return sub
        if booth_state.job_files(self.spool, name) == ["refused"]:
            return "refused"
        return None

    def check_dark(self, f, what):
        """Every lamp the sim shows lit is one a job lit since the fault began (an open ledger
        exposure recorded after it), within DARK_BOUND_S; otherwise a lamp was left on."""
        t0 = time.monotonic()
        last = None
        while time.monotonic() - t0 < DARK_BOUND_S:
            g = self.sim.get()
            if g is not None:
                legit = booth_state.Ledger(self.ledger_path).open_lamp_mask(f.unix_ms_start)
                stray = g.get("lit", 0) & ~legit
                if stray == 0:
                    f.dark_ms = max(f.dark_ms or 0.0, (time.monotonic() - t0) * 1000.0)
                    return
                last = g
            time.sleep(0.01)
        if last is None:
            self.finding(f"{f.describe()}: the controller's `get` did not answer for {DARK_BOUND_S} s {what}")
            return
        self.lamps_left_on.append(f"{f.describe()}: lit=0x{last.get('lit', 0):03x} {DARK_BOUND_S} s {what} "
                                  f"(no open ledger exposure since the fault; stuck=0x{last.get('stuck', 0):03x})")
        self.log("LAMP LEFT ON: " + self.lamps_left_on[-1])

    # --- jobs and the operator ------------------------------------------------------------
    def submit(self, index, rng):
        name = f"soak_{index:03d}"
        lamps = list(self.lamp_names)
        if rng.random() < 0.25:  # a lamp subset: the outputs must hold exactly these lamps
            for drop in rng.sample(lamps[1:], 2):
                lamps.remove(drop)
        job = {"name": name, "artwork": f"soak-artwork-{index % 3}"}
        if lamps != self.lamp_names:
            job["lamps"] = lamps
        incoming = os.path.join(self.spool, "incoming")
        os.makedirs(incoming, exist_ok=True)
        tmp = os.path.join(incoming, "." + name + ".json")
        with open(tmp, "w") as fh:
            json.dump(job, fh)
        os.rename(tmp, os.path.join(incoming, name + ".json"))
        self.jobs[name] = {"lamps": lamps, "artwork": job["artwork"]}
        self.job_order.append(name)
        self.log(f"submitted {name} ({len(lamps)} lamps)")

    def operator(self, state):
        """What the person at the booth does: resumes interrupted jobs, clears a fault once the
        cause is gone (the fault functions undo their causes before returning)."""
        if not self.daemon.proc.running():
            return
        interrupted = os.path.join(self.spool, "interrupted")
        if os.path.isdir(interrupted):
            for f in sorted(os.listdir(interrupted)):
                if f.endswith(".json") and not f.endswith(".result.json") and not f.startswith("."):
                    rc = subprocess.call([self.impasto, "booth", "resume", f[:-5], "--spool", self.spool],
                                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                    self.log(f"operator: booth resume {f[:-5]} -> {rc}")
                    self.resumes += rc == 0
        regs, _ = self.poller.snapshot()
        if regs and regs[panel.REG_BOOTH_STATE] == panel.BOOTH_FAULT and regs[panel.REG_FAULT_CAUSE] != 1:
            if time.monotonic() - state.get("last_clear", 0.0) > 2.0:
                state["last_clear"] = time.monotonic()
                rc = subprocess.call([self.impasto, "booth", "clear", "--spool", self.spool],
                                     stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                self.clears += 1
                self.log(f"operator: booth clear (fault cause {regs[panel.REG_FAULT_CAUSE]}) -> {rc}")

    # --- the run ---------------------------------------------------------------------------
    def run(self, plan):
        rng = random.Random(self.args.seed * 7919 + 1)
        op_state = {}
        fi = 0
        deadline = time.monotonic() + self.args.deadline_s
        submitted = 0
        while True:
            prog = self.progress()
            self.operator(op_state)
            now = time.monotonic()
            pending = [n for n in self.job_order if not self.filed(n)]
            for f in plan[fi:]:  # a job filed before its faults came passes them on
                while f.job + 1 < self.args.jobs and f.job < submitted and self.filed(f"soak_{f.job:03d}"):
                    f.job += 1
                    f.t_start = None
            # Faults stay with the jobs they aim at: job k waits until every fault aimed before
            # it has been injected.
            while (submitted < self.args.jobs and len(pending) < WINDOW_JOBS
                   and all(p.job >= submitted for p in plan[fi:])):
                self.submit(submitted, rng)
                submitted += 1
                pending.append(self.job_order[-1])
            if fi < len(plan) and self.trigger_due(plan[fi], prog, submitted):
                self.inject(plan[fi])
                fi += 1
                continue
            if submitted == self.args.jobs and fi == len(plan) and not pending:
                return True
            if now > deadline:
                self.finding(f"the soak did not finish within {self.args.deadline_s} s "
                             f"({len(pending)} jobs not filed, {len(plan) - fi} faults not injected)")
                return False
            time.sleep(0.02)

    def trigger_due(self, f, prog, submitted):
        """Due once the fault's job has saved f.frames frames, then f.delay_ms later.  A job
        filed before that passes the fault on to the next job (the last job's go to the idle
        booth)."""
        name = f"soak_{f.job:03d}"
        if f.job >= submitted:
            return False
        p = prog.get(name, {"claimed": False, "frames": 0})
        if not (self.filed(name) or (p["claimed"] and p["frames"] >= f.frames)):
            return False
        if f.t_start is None:
            f.t_start = time.monotonic()
        return time.monotonic() - f.t_start >= f.delay_ms / 1000.0

    def inject(self, f):
        inject, _ = faults.KINDS[f.kind]
        f.t_start = time.monotonic()
        f.unix_ms_start = booth_state.now_unix_ms()
        note = inject(self, f)
        f.t_end = time.monotonic()
        f.unix_ms_end = booth_state.now_unix_ms()
        f.note = note if note is not None else "skipped"
        self.log(f"{f.describe()}: {f.note} ({(f.t_end - f.t_start):.1f} s)")

    def finish(self):
        """Stops the daemon as a person would (SIGTERM, once the booth is quiet), reads the
        controller's counters with no daemon on the link."""
        end = time.monotonic() + 10.0
        while time.monotonic() < end:
            regs, _ = self.poller.snapshot()
            if regs and regs[panel.REG_BOOTH_STATE] != panel.BOOTH_FAULT:
                break
            self.operator({})
            time.sleep(0.2)
        self.stop_daemon("at the end")
        g = self.sim.get()
        if g is None or g.get("lit", 0):
            self.lamps_left_on.append(f"after the final stop: {g}")
        self.dose_after = booth_procs.read_controller_dose(self.impasto, self.sim.link,
                                                           os.path.join(self.work, "logs", "rig_dose.log"))

def parse_args(argv):
    p = argparse.ArgumentParser(prog="booth soak", description=__doc__.split("\n\n")[0])
    p.add_argument("--build-dir", required=True)
    p.add_argument("--jobs", type=int, default=100)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--faults", default="all",
                   help="comma-separated kinds, 'all' or 'none': " + ", ".join(faults.KINDS))
    p.add_argument("--size", default="160x120", help="the camera's frame, WxH")
    p.add_argument("--settle-ms", type=int, default=40)
    p.add_argument("--exposure-ms", type=int, default=20)
    p.add_argument("--work", help="the soak's folder (default BUILD_DIR/soak; removed first)")
    p.add_argument("--deadline-s", type=int, default=0, help="give up after this long (default: 60 + 20 per job)")
    p.add_argument("--verbose", action="store_true", help="print the soak's log as it goes")
    a = p.parse_args(argv)
    if a.faults == "all":
        a.kinds = list(faults.KINDS)
    elif a.faults == "none":
        a.kinds = []
    else:
        a.kinds = [k.strip() for k in a.faults.split(",") if k.strip()]
        bad = [k for k in a.kinds if k not in faults.KINDS]
        if bad:
            p.error(f"unknown fault kind(s) {', '.join(bad)}; known: {', '.join(faults.KINDS)}")
    if a.jobs < 1 or not a.size.count("x") == 1:
        p.error("--jobs must be >= 1 and --size WxH")
    if not a.deadline_s:
        a.deadline_s = 60 + 20 * a.jobs
    return a


def main(argv):
    args = parse_args(argv)
    # CTest's timeout and a Ctrl-C stop the soak through its finally: the booth's processes
    # (each in a session of its own) are stopped and the tmpfs unmounted.
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))
    soak = Soak(args)
    for b in ("impasto", "impastod", "impasto-fw-sim"):
        if not os.access(os.path.join(soak.bin, b), os.X_OK):
            print(f"soak: {soak.bin}/{b} is missing: build first (./booth build)", file=sys.stderr)
            return 3
    plan = make_plan(random.Random(args.seed), args.kinds, args.jobs) if args.kinds else []
    t0 = time.monotonic()
    try:
        try:
            soak.prepare()
        except (booth_setup.SetupError, RuntimeError) as e:
            print(f"soak: setting up the booth failed: {e}", file=sys.stderr)
            return 3
        if "disk_full" in args.kinds and not soak.small_disk:
            print("soak: disk_full skipped: it needs root to mount a small tmpfs of its own", file=sys.stderr)
        soak.log(f"plan: {len(plan)} faults over {args.jobs} jobs, seed {args.seed}")
        try:
            soak.run(plan)
        except RuntimeError as e:  # a process that would not start again
            soak.finding(f"the soak stopped: {e}")
        soak.finish()
        lines, details, rc = soak_report.report(soak, plan)
    finally:
        soak.stop_all()
        soak.unmount_disk()
    head = (f"soak: {args.jobs} jobs, seed {args.seed}, {args.size}, {time.monotonic() - t0:.0f} s "
            f"(work {soak.work}; logs/, faults.log, summary.txt)")
    text = "\n".join([head] + lines + details) + "\n"
    with open(os.path.join(soak.work, "summary.txt"), "w") as fh:
        fh.write(text)
    print(text, end="")
    return rc


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
