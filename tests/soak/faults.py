"""The soak's fault kinds.  Each is a function of (soak, fault) that injects the fault, undoes
what a person would undo (closes the door, un-sticks the lamp, frees the disk, restarts what
was killed) and returns a note; the soak's operator loop then does the operator's part
(`impasto booth clear`, `impasto booth resume`).  Each kind states the outcomes a job it hit
may end in: anything else is reported as unexpected.

Random choices come from the fault's own generator (fault.rng), seeded from --seed, so a seed
gives the same faults with the same parameters at the same points of the jobs' progress.
"""
import os
import time

import panel

DONE, FAILED, RESUMED = "done", "failed", "interrupted-and-resumed"


def _wait_lit(soak, timeout_s):
    """Waits until the controller has a lamp lit (mid-exposure); False if none lit in time."""
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        g = soak.sim.get()
        if g and g.get("lit", 0):
            return True
        time.sleep(0.005)
    return False


def kill9(soak, f):
    soak.poller.pause()
    soak.daemon.proc.kill()
    soak.check_dark(f, "after kill -9 of impastod")
    soak.start_daemon()
    return "impastod killed (SIGKILL) and restarted; interrupted jobs resumed by the operator"


def sigterm(soak, f):
    rc = soak.stop_daemon(f"({f.describe()})")
    soak.check_dark(f, "after SIGTERM of impastod")
    soak.start_daemon()
    return f"impastod stopped by SIGTERM (exit {rc}) and restarted"


def _torn(soak, f, path, text):
    soak.stop_daemon(f"({f.describe()})")
    soak.check_dark(f, "after SIGTERM before tearing a tail")
    with open(path, "ab") as fh:
        fh.write(text.encode())
    soak.start_daemon()


def torn_journal(soak, f):
    before = soak.count_events("journal_repaired")
    _torn(soak, f, soak.journal_path, '{"t": "2026-01-01T00:00:00.000Z", "event": "claimed", "job_fi')
    end = time.monotonic() + 5.0
    while soak.count_events("journal_repaired") == before and time.monotonic() < end:
        time.sleep(0.05)
    repaired = soak.count_events("journal_repaired") > before
    if not repaired:
        soak.finding("a torn journal tail was not repaired at restart (no journal_repaired)")
    return f"half a line appended to journal.jsonl while stopped; repaired at restart: {repaired}"


def torn_ledger(soak, f):
    _torn(soak, f, soak.ledger_path, '{"record": "on", "id": 99999, "t": "2026-01-01T00:00:0')
    return "half a record appended to dose.jsonl while stopped; impastod restarted on it"


def fwsim_kill(soak, f):
    soak.sim.proc.kill()
    time.sleep(f.rng.uniform(0.2, 1.0))
    soak.sim.start()
    soak.check_dark(f, "after impasto-fw-sim was killed and restarted")
    return "impasto-fw-sim killed (SIGKILL) and restarted (dose kept in its --persist file)"


def mcu_reset(soak, f):
    lit = _wait_lit(soak, 3.0)
    soak.sim.cmd("reset 3")
    soak.check_dark(f, "after an MCU reset")
    return f"MCU software reset {'mid-exposure' if lit else 'while dark'}"


def mcu_hang(soak, f):
    ms = f.rng.choice([f.rng.randrange(150, 450), f.rng.randrange(600, 900)])
    lit = _wait_lit(soak, 3.0)
    soak.sim.cmd(f"hang {ms}")
    time.sleep(ms / 1000.0)
    soak.check_dark(f, f"after a {ms} ms controller hang")
    return f"controller hang {ms} ms {'mid-exposure' if lit else 'while dark'}" + (
        " (past the 500 ms watchdog: a latched reset)" if ms > 500 else "")


def stuck_lamp(soak, f):
    lamp = f.rng.randrange(9)
    end = time.monotonic() + 3.0
    while time.monotonic() < end:  # armed, so the stuck lamp draws current and latches
        g = soak.sim.get()
        if g and g.get("relay"):
            break
        time.sleep(0.01)
    soak.sim.cmd(f"stuck {lamp}")
    soak.check_dark(f, f"with lamp {lamp} stuck on (the controller must latch and cut it)")
    time.sleep(0.3)
    soak.sim.cmd("stuck none")
    return f"lamp {lamp} stuck on, latched, un-stuck, then cleared by the operator"


def _link(kind):
    def inject(soak, f):
        rate = round(f.rng.uniform(0.05, 0.3), 2)
        hold_s = f.rng.uniform(1.0, 3.0)
        soak.sim.cmd(f"seed {f.rng.randrange(1, 1 << 30)}")
        soak.sim.cmd(f"link {kind} {rate}")
        time.sleep(hold_s)
        soak.sim.cmd("link off")
        soak.check_dark(f, f"after link {kind} {rate}")
        return f"link {kind} at rate {rate} for {hold_s:.1f} s, both directions"
    return inject


def camera_hang(soak, f):
    hold_s = f.rng.uniform(1.0, 3.5)
    soak.relay.hang()
    time.sleep(hold_s)
    soak.relay.unhang()
    soak.check_dark(f, "after the camera hang")
    return f"camera silent for {hold_s:.1f} s (frame_timeout_ms {soak.frame_timeout_ms})"


def disk_full(soak, f):
    if not soak.small_disk:
        return None
    filler = os.path.join(soak.disk_root, "filler.bin")  # beside output/, on its filesystem
    st = os.statvfs(soak.output)
    free = st.f_bavail * st.f_frsize
    leave = f.rng.choice([0, 64 * 1024, 512 * 1024])
    with open(filler, "wb") as fh:
        try:
            os.posix_fallocate(fh.fileno(), 0, max(0, free - leave))
        except OSError:
            pass
    hold_s = f.rng.uniform(1.0, 3.0)
    time.sleep(hold_s)
    os.unlink(filler)
    soak.check_dark(f, "after the disk was full")
    return f"output disk filled to {leave // 1024} KiB free for {hold_s:.1f} s"


def door_sim(soak, f):
    hold_s = f.rng.uniform(0.3, 1.5)
    soak.sim.cmd("door open")
    soak.check_dark(f, "with the controller's door interlock open")
    time.sleep(hold_s)
    soak.sim.cmd("door closed")
    return f"controller door interlock open for {hold_s:.1f} s, then cleared by the operator"


def door_gpio(soak, f):
    hold_s = f.rng.uniform(0.3, 2.0)
    soak.set_gpio_door(True)
    soak.check_dark(f, "with the host's door switch open")
    time.sleep(hold_s)
    soak.set_gpio_door(False)
    return f"booth door (host GPIO) open for {hold_s:.1f} s"


def _panel(kind):
    def inject(soak, f):
        what, ok = panel.misbehave(kind, soak.daemon.port, f.rng.randrange(1 << 30))
        if not ok:
            soak.finding(f"{kind}: {what}")
        soak.check_dark(f, f"after {kind}")
        return what
    return inject


# kind: (inject, outcomes a job it hit may end in)
KINDS = {
    "kill9": (kill9, {DONE, RESUMED}),
    "sigterm": (sigterm, {DONE, FAILED}),
    "fwsim_kill": (fwsim_kill, {DONE, FAILED}),
    "mcu_reset": (mcu_reset, {DONE}),
    "mcu_hang": (mcu_hang, {DONE, FAILED}),
    "stuck_lamp": (stuck_lamp, {DONE, FAILED}),
    "link_drop": (_link("drop"), {DONE}),
    "link_dup": (_link("dup"), {DONE}),
    "link_reorder": (_link("reorder"), {DONE}),
    "link_corrupt": (_link("corrupt"), {DONE}),
    "camera_hang": (camera_hang, {DONE, FAILED}),
    "disk_full": (disk_full, {DONE, FAILED}),
    "torn_journal": (torn_journal, {DONE, FAILED}),
    "torn_ledger": (torn_ledger, {DONE, FAILED}),
    "door_sim": (door_sim, {DONE, FAILED}),
    "door_gpio": (door_gpio, {DONE}),
    "panel_slowloris": (_panel("panel_slowloris"), {DONE}),
    "panel_garbage": (_panel("panel_garbage"), {DONE}),
    "panel_fc17": (_panel("panel_fc17"), {DONE}),
}
