"""What the booth left on disk, read from outside the daemon: the journal, the dose ledger, the
spool folders and the job outputs; and the soak's end-of-run checks over them."""
import calendar
import json
import os
import re
import time


def read_jsonl(path):
    """Every whole, parseable line of a JSON-lines file; a torn or foreign line is skipped
    (the daemon cuts a torn tail off itself at its next start)."""
    out = []
    try:
        with open(path, "rb") as f:
            data = f.read()
    except FileNotFoundError:
        return out
    for raw in data.split(b"\n"):
        if not raw.strip():
            continue
        try:
            obj = json.loads(raw)
        except ValueError:
            continue
        if isinstance(obj, dict):
            out.append(obj)
    return out


class Ledger:
    """The dose ledger read as `impasto dose` reads it (daemon/dose_ledger.h): an exposure is
    an "on" and an "off" sharing an id; an "on" without its "off" is open, charged up to now."""

    def __init__(self, path):
        self.ons, self.offs = {}, {}
        for r in read_jsonl(path):
            if r.get("record") == "on":
                self.ons[r.get("id")] = r
            elif r.get("record") == "off":
                self.offs.setdefault(r.get("id"), []).append(r)

    def open_exposures(self):
        return [r for i, r in self.ons.items() if i not in self.offs]

    def open_lamp_mask(self, since_unix_ms):
        """Lamps that may be lit legitimately: open exposures recorded at or after since."""
        mask = 0
        for r in self.open_exposures():
            if r.get("t_unix_ms", 0) >= since_unix_ms and isinstance(r.get("rig_lamp"), int):
                mask |= 1 << r["rig_lamp"]
        return mask

    def per_lamp_ms(self, now_unix_ms):
        """Charged on-time per controller lamp, ms: the longer of the host's and the
        controller's count for each closed exposure, open ones up to now."""
        out = {}
        for i, on in self.ons.items():
            lamp = on.get("rig_lamp")
            if not isinstance(lamp, int):
                continue
            if i in self.offs:
                off = self.offs[i][0]
                ms = max(off.get("on_ms") or 0.0, off.get("controller_on_ms") or 0.0)
            else:
                ms = max(0.0, now_unix_ms - on.get("t_unix_ms", now_unix_ms))
            out[lamp] = out.get(lamp, 0.0) + ms
        return out

    def closed_twice(self):
        return [i for i, offs in self.offs.items() if len(offs) > 1]


SPOOL_DIRS = ("incoming", "running", "done", "failed", "interrupted")


def job_files(spool, name):
    """Where NAME's job file is now: the spool folders holding NAME.json, plus refusals
    (failed/NAME.refused-*.json)."""
    where = []
    for sub in SPOOL_DIRS:
        if os.path.exists(os.path.join(spool, sub, name + ".json")):
            where.append(sub)
    failed = os.path.join(spool, "failed")
    if os.path.isdir(failed):
        for f in os.listdir(failed):
            if f.startswith(name + ".refused-") and not f.endswith(".result.json"):
                where.append("refused")
    return where


def read_json(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def partial_files(roots):
    """Temporaries an atomic write leaves when cut short (common/atomic_file.cpp: ".NAME.tmpPID_N")
    or any dot file: none may be left once the daemon has stopped."""
    out = []
    for root in roots:
        for dirpath, _dirs, files in os.walk(root):
            for f in files:
                if ".tmp" in f or f.startswith("."):
                    out.append(os.path.join(dirpath, f))
    return out


_FRAME_RE = re.compile(r"^(\d\d)_([A-Za-z0-9]+)\.(tif|json)$")


def check_frames(output, name, lamps):
    """A done job's frames folder against its lamps: (lost, duplicated, problems) where lost
    counts lamps without both an image and a sidecar and duplicated counts extra files (a lamp
    twice, a lamp not in the job, an image without its sidecar's lamp)."""
    frames_dir = os.path.join(output, name, "frames")
    problems = []
    seen = {}
    try:
        files = sorted(os.listdir(frames_dir))
    except FileNotFoundError:
        files = []
    for f in files:
        m = _FRAME_RE.match(f)
        if not m:
            continue
        seen.setdefault((m.group(2), m.group(3)), []).append(f)
    lost = dup = 0
    for lamp in lamps:
        missing = False
        for ext in ("tif", "json"):
            n = len(seen.get((lamp, ext), []))
            if n == 0:
                missing = True
                problems.append(f"{name}: no frames/NN_{lamp}.{ext}")
            elif n > 1:
                dup += n - 1
                problems.append(f"{name}: {n} files for lamp {lamp} .{ext}: {seen[(lamp, ext)]}")
        side = seen.get((lamp, "json"))
        if side:
            meta = read_json(os.path.join(frames_dir, side[0]))
            if not meta or meta.get("lamp") != lamp:
                problems.append(f"{name}: {side[0]} does not name lamp {lamp}")
                missing = True
        lost += missing
    for (lamp, _ext), fs in seen.items():
        if lamp not in lamps:
            dup += len(fs)
            problems.append(f"{name}: frames of lamp {lamp}, not in the job: {fs}")
    return lost, dup, problems


def utc_ms(text):
    """The journal's "t" (UTC, 2026-12-21T21:45:52.561Z) as unix ms; 0 when unreadable."""
    try:
        base = calendar.timegm(time.strptime(text[:19], "%Y-%m-%dT%H:%M:%S"))
        return base * 1000 + int(text[20:23])
    except (ValueError, IndexError):
        return 0


def now_unix_ms():
    return int(time.time() * 1000)
