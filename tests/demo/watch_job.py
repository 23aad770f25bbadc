#!/usr/bin/env python3
"""Follows one impastod job through the spool's journal and prints a line per change.

  watch_job.py --spool DIR --job NAME --daemon-pid PID [--panel HOST:PORT] [--stall-s S]

The journal (host/daemon/journal.h) is JSON lines, appended whole.  The events read here:
claimed / done / failed / refused carry "job_file"; capturing, frame_saved, frame_invalidated
and processing carry "job"; lamp_on and frame carry neither, so they are taken as this job's
once it has been claimed (the daemon runs one job at a time).  Lamp k is counted from the
frames saved so far, so a retaken frame prints its lamp again with the same k.

With --panel, the Modbus panel (protocol/modbus.md, input registers 0-9, the same in map
versions 1 and 2) is read on every poll over a plain Modbus TCP socket, and the booth states
it showed are printed at the end: the panel, not only the journal, followed the job.

Exit 0: the job is filed in done/; 1: it failed or was refused (the error is printed);
3: nothing new in the journal for --stall-s seconds; 4: the daemon exited.
"""
import argparse
import json
import os
import socket
import struct
import sys
import time

PANEL_STATES = {0: "idle", 1: "capturing", 2: "processing", 3: "fault", 4: "stopping", 5: "paused"}


class Panel:
    """A minimal Modbus TCP client: function 04, read input registers 0..9."""

    def __init__(self, host, port):
        self.addr = (host, port)
        self.sock = None
        self.tid = 0

    def read(self):
        try:
            if self.sock is None:
                self.sock = socket.create_connection(self.addr, timeout=1.0)
            self.tid = (self.tid + 1) & 0xFFFF
            # MBAP header (transaction, protocol 0, length 6, unit 1), then PDU 04 addr 0 count 10.
            self.sock.sendall(struct.pack(">HHHBBHH", self.tid, 0, 6, 1, 4, 0, 10))
            want = 7 + 2 + 20
            data = b""
            while len(data) < want:
                chunk = self.sock.recv(want - len(data))
                if not chunk:
                    raise OSError("panel closed the connection")
                data += chunk
            if data[7] != 4 or data[8] != 20:
                raise OSError("unexpected panel reply")
            return list(struct.unpack(">10H", data[9:29]))
        except OSError:
            if self.sock is not None:
                self.sock.close()
            self.sock = None
            return None


def daemon_alive(pid):
    try:
        with open(f"/proc/{pid}/stat") as f:
            # The state follows the command name in parentheses; Z = exited, not yet reaped.
            return f.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--spool", required=True)
    ap.add_argument("--job", required=True)
    ap.add_argument("--daemon-pid", type=int, required=True)
    ap.add_argument("--panel", default="")
    ap.add_argument("--stall-s", type=float, default=300.0)
    a = ap.parse_args()

    job_file = a.job + ".json"
    journal = os.path.join(a.spool, "journal.jsonl")
    panel = None
    if a.panel:
        host, port = a.panel.rsplit(":", 1)
        panel = Panel(host, int(port))
    panel_states = []
    t0 = time.monotonic()
    last_change = t0
    offset = 0
    pending = b""
    claimed = False
    lamps_total = 0
    saved = 0
    outcome = None

    def say(text):
        print(f"  {text} ({time.monotonic() - t0:.1f} s)", flush=True)

    def note_panel():
        regs = panel.read() if panel else None
        if regs:
            state = PANEL_STATES.get(regs[1], str(regs[1]))
            if not panel_states or panel_states[-1] != state:
                panel_states.append(state)
        return regs

    while outcome is None:
        note_panel()
        try:
            with open(journal, "rb") as f:
                f.seek(offset)
                data = f.read()
        except FileNotFoundError:
            data = b""
        offset += len(data)
        pending += data
        *lines, pending = pending.split(b"\n")
        for raw in lines:
            try:
                e = json.loads(raw)
            except ValueError:
                continue
            ev = e.get("event", "")
            mine = e.get("job_file") == job_file or e.get("job") == a.job
            if ev == "claimed" and mine:
                claimed = True
                say("claimed by impastod")
            elif not claimed:
                continue
            elif ev == "capturing" and mine:
                lamps_total = int(e.get("lamps", 0))
                say(f"capture: {lamps_total} lamps and a dark frame")
            elif ev == "frame" and e.get("lamp") == "":
                say("capture: dark frame")
            elif ev == "lamp_on":
                say(f"capture: lamp {saved + 1} of {lamps_total} ({e.get('lamp', '?')})")
            elif ev == "frame_saved" and mine:
                saved += 1
            elif ev == "frame_invalidated" and mine:
                say(f"capture: {e.get('frame')} invalidated ({e.get('cause')}), retaking")
            elif ev == "processing" and mine:
                say("processing: flat-field, estimate, archive, preview")
            elif ev in ("done", "failed", "refused") and mine:
                outcome = ev
                err = e.get("error") or {}
                if ev == "done":
                    say("done")
                else:
                    say(f"{ev}: {err.get('where', '')}: {err.get('message', '')} [{err.get('code', '')}]")
            elif ev in ("fault", "rig_event", "stop_requested"):
                say(f"booth: {ev} {json.dumps({k: v for k, v in e.items() if k not in ('t', 'event')})}")
            else:
                continue
            last_change = time.monotonic()
        if outcome is not None:
            break
        if not daemon_alive(a.daemon_pid):
            print("watch_job: impastod exited while the job was queued or running", file=sys.stderr)
            return 4
        if time.monotonic() - last_change > a.stall_s:
            print(f"watch_job: nothing new in {journal} for {a.stall_s:g} s: stalled", file=sys.stderr)
            return 3
        time.sleep(0.05)

    # The result is filed before the journal says so (daemon.cpp ReapJob); the job file moves
    # in after its result.  Give the panel a moment to publish the finished job.
    sub = "done" if outcome == "done" else "failed"
    end = time.monotonic() + 5.0
    while time.monotonic() < end:
        regs = note_panel()
        filed = all(os.path.exists(os.path.join(a.spool, sub, a.job + x)) for x in (".json", ".result.json"))
        if filed and (panel is None or (regs and regs[1] in (0, 3))):
            break
        time.sleep(0.05)
    if panel:
        regs = note_panel()
        if regs:
            completed = (regs[5] << 16) | regs[6]
            failed = (regs[7] << 16) | regs[8]
            print(f"  panel {a.panel}: {' -> '.join(panel_states)}; completed {completed}, "
                  f"failed {failed}, queued {regs[9]}, last_error {regs[4]}", flush=True)
        else:
            print(f"  panel {a.panel}: not readable", flush=True)
    return 0 if outcome == "done" else 1


if __name__ == "__main__":
    try:
        sys.exit(main())
    except KeyboardInterrupt:
        sys.exit(130)
