"""The soak's running booth: impasto-fw-sim (the lamp controller), a relay in front of its
control socket for the camera (so the camera alone can be made to hang), and impastod.

Every process is started in a session of its own and stopped by its own pid only.
"""
import json
import os
import re
import signal
import socket
import subprocess
import threading
import time


def sim_control(path, command, timeout_s=1.0):
    """One line to the fw-sim's control socket and its one-line answer; None when unreachable
    or silent within timeout_s."""
    try:
        with socket.socket(socket.AF_UNIX, socket.SOCK_STREAM) as s:
            s.settimeout(timeout_s)
            s.connect(path)
            s.sendall((command + "\n").encode())
            data = b""
            while not data.endswith(b"\n"):
                chunk = s.recv(512)
                if not chunk:
                    break
                data += chunk
        return data.decode(errors="replace").strip() if data.endswith(b"\n") else None
    except OSError:
        return None


def parse_get(line):
    """`get`'s `key=value ...` as a dict of ints (hex where 0x)."""
    out = {}
    for item in (line or "").split():
        key, _, value = item.partition("=")
        try:
            out[key] = int(value, 0)
        except ValueError:
            pass
    return out


class Process:
    """A child in its own session with its output in a log file."""

    def __init__(self, name, log_path):
        self.name = name
        self.log_path = log_path
        self.proc = None

    def start(self, argv):
        log = open(self.log_path, "a")
        log.write(f"--- start {' '.join(argv)} at {time.time():.3f}\n")
        log.flush()
        self.proc = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                     stdin=subprocess.DEVNULL, start_new_session=True)
        log.close()

    def running(self):
        return self.proc is not None and self.proc.poll() is None

    def signal(self, sig):
        if self.running():
            os.kill(self.proc.pid, sig)

    def wait(self, timeout_s):
        """Exit status, or None if still running after timeout_s."""
        if self.proc is None:
            return None
        try:
            return self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def kill(self):
        self.signal(signal.SIGKILL)
        return self.wait(10)


class FwSim:
    """impasto-fw-sim on a unix link with a control socket; its dose counters persist in a file
    across kills and restarts, as the firmware's survive resets in backup RAM."""

    def __init__(self, binary, work):
        self.binary = binary
        self.link = os.path.join(work, "fw.sock")
        self.control = os.path.join(work, "fw-control.sock")
        self.persist = os.path.join(work, "fw-dose.bin")
        self.proc = Process("impasto-fw-sim", os.path.join(work, "logs", "fw-sim.log"))

    def start(self):
        for p in (self.link, self.control):
            if os.path.exists(p):
                os.unlink(p)
        self.proc.start([self.binary, "--link", "unix:" + self.link, "--control", self.control,
                         "--persist", self.persist])
        end = time.monotonic() + 5.0
        while time.monotonic() < end:
            if os.path.exists(self.link) and sim_control(self.control, "get"):
                return
            if not self.proc.running():
                break
            time.sleep(0.02)
        raise RuntimeError(f"impasto-fw-sim did not open {self.link} within 5 s (log {self.proc.log_path})")

    def cmd(self, command):
        return sim_control(self.control, command)

    def get(self):
        line = sim_control(self.control, "get", timeout_s=0.5)
        return parse_get(line) if line and line.startswith("lamps=") else None


class CameraRelay:
    """The camera's `get`s pass through here to the fw-sim's control socket.  While hung it
    accepts and reads but never answers (a camera that stopped delivering frames); when the
    hang ends those connections are closed unanswered."""

    def __init__(self, path, target):
        self.path = path
        self.target = target
        self.hung = threading.Event()
        self.stop = threading.Event()
        self.held = []
        self.lock = threading.Lock()
        if os.path.exists(path):
            os.unlink(path)
        self.server = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        self.server.bind(path)
        self.server.listen(16)
        self.server.settimeout(0.1)
        self.thread = threading.Thread(target=self._serve, name="camera-relay", daemon=True)
        self.thread.start()

    def _serve(self):
        while not self.stop.is_set():
            try:
                conn, _ = self.server.accept()
            except socket.timeout:
                continue
            except OSError:
                return
            threading.Thread(target=self._relay, args=(conn,), daemon=True).start()

    def _relay(self, conn):
        conn.settimeout(2.0)
        try:
            line = b""
            while not line.endswith(b"\n"):
                chunk = conn.recv(256)
                if not chunk:
                    conn.close()
                    return
                line += chunk
            if self.hung.is_set():
                with self.lock:
                    self.held.append(conn)
                return
            answer = sim_control(self.target, line.decode(errors="replace").strip())
            if answer is not None:
                conn.sendall((answer + "\n").encode())
        except OSError:
            pass
        conn.close()

    def hang(self):
        self.hung.set()

    def unhang(self):
        self.hung.clear()
        with self.lock:
            held, self.held = self.held, []
        for c in held:
            c.close()

    def close(self):
        self.stop.set()
        self.unhang()
        self.server.close()
        self.thread.join(2)


class Daemon:
    """impastod with the soak's configuration."""

    def __init__(self, binary, work, config):
        self.binary = binary
        self.config_path = os.path.join(work, "impastod.json")
        with open(self.config_path, "w") as f:
            json.dump(config, f, indent=2)
        self.port = config["modbus"]["port"]
        self.proc = Process("impastod", os.path.join(work, "logs", "impastod.log"))
        self.starts = 0

    def start(self, timeout_s=15.0):
        self.proc.start([self.binary, "--config", self.config_path])
        self.starts += 1
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if not self.proc.running():
                raise RuntimeError(f"impastod exited {self.proc.proc.returncode} at start "
                                   f"(log {self.proc.log_path})")
            try:
                with socket.create_connection(("127.0.0.1", self.port), timeout=0.2):
                    return
            except OSError:
                time.sleep(0.05)
        raise RuntimeError(f"impastod's panel did not open on port {self.port} within {timeout_s} s")

    def terminate(self, timeout_s=30.0):
        """SIGTERM; the exit status (None: it did not stop in time and was killed)."""
        self.proc.signal(signal.SIGTERM)
        rc = self.proc.wait(timeout_s)
        if rc is None:
            self.proc.kill()
        return rc


_DOSE_RE = re.compile(r"^lamp (\d+) dose (\d+) ms")


def read_controller_dose(impasto, link, log_path):
    """The controller's own per-lamp on-time counters (GET_DOSE through `impasto rig dose`),
    {lamp: ms}.  Only while no daemon holds the link: a new session darkens and disarms."""
    out = subprocess.run([impasto, "rig", "--port", "unix:" + link, "dose"],
                         capture_output=True, text=True, timeout=30)
    with open(log_path, "a") as f:
        f.write(out.stdout + out.stderr)
    if out.returncode != 0:
        raise RuntimeError(f"impasto rig dose failed ({out.returncode}): {out.stderr.strip()}")
    dose = {}
    for line in out.stdout.splitlines():
        m = _DOSE_RE.match(line)
        if m:
            dose[int(m.group(1))] = int(m.group(2))
    if len(dose) != 9:
        raise RuntimeError(f"impasto rig dose: expected 9 lamps, got {out.stdout!r}")
    return dose
