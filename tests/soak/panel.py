"""Modbus TCP clients of impastod's panel (protocol/modbus.md): a well-behaved one that polls
every 100 ms and measures the heartbeat register's gaps, and three misbehaving ones."""
import random
import socket
import struct
import threading
import time

REG_BOOTH_STATE = 1
REG_HEARTBEAT = 2
REG_FAULT_CAUSE = 20
REG_JOBS_INTERRUPTED = 21
BOOTH_FAULT = 3


def mbap(tid, pdu, unit=1):
    return struct.pack(">HHHB", tid, 0, len(pdu) + 1, unit) + pdu


def recv_exact(sock, n):
    data = b""
    while len(data) < n:
        chunk = sock.recv(n - len(data))
        if not chunk:
            raise ConnectionError("closed by the server")
        data += chunk
    return data


def recv_reply(sock):
    """One Modbus TCP reply: (transaction id, PDU)."""
    tid, _pid, length, _unit = struct.unpack(">HHHB", recv_exact(sock, 7))
    return tid, recv_exact(sock, length - 1)


def read_input_registers(sock, tid, start, count):
    sock.sendall(mbap(tid, struct.pack(">BHH", 4, start, count)))
    rtid, pdu = recv_reply(sock)
    if rtid != tid or pdu[0] != 4 or pdu[1] != 2 * count:
        raise ConnectionError(f"unexpected reply {pdu[:3].hex()} to read {tid}")
    return list(struct.unpack(f">{count}H", pdu[2:2 + 2 * count]))


class PanelPoller(threading.Thread):
    """Reads registers 0..27 every 100 ms.  The heartbeat gap is the time between two changes
    of the heartbeat register seen on one connection to one daemon run; the soak pauses the
    poller around its own restarts so a daemon it stopped is not counted as a hung one."""

    def __init__(self, port, period_s=0.1):
        super().__init__(name="panel-poller", daemon=True)
        self.port = port
        self.period_s = period_s
        self.lock = threading.Lock()
        self.regs = None
        self.regs_t = 0.0
        self.max_gap_ms = 0.0
        self.max_gap_at = ""
        self.reads = 0
        self.failures = 0
        self.epoch = 0  # bumped on pause: a gap never spans two epochs
        self.active = threading.Event()
        self.stop_event = threading.Event()

    def pause(self):
        with self.lock:
            self.epoch += 1
            self.regs = None
        self.active.clear()

    def resume(self):
        with self.lock:
            self.epoch += 1
        self.active.set()

    def snapshot(self):
        with self.lock:
            return (list(self.regs) if self.regs else None), self.regs_t

    def stop(self):
        self.stop_event.set()
        self.active.set()
        self.join(3)

    def run(self):
        tid = 0
        while not self.stop_event.is_set():
            self.active.wait()
            with self.lock:
                epoch = self.epoch
            try:
                sock = socket.create_connection(("127.0.0.1", self.port), timeout=1.0)
            except OSError:
                time.sleep(self.period_s)
                continue
            last_hb, last_change = None, None
            try:
                while not self.stop_event.is_set() and self.active.is_set():
                    with self.lock:
                        if self.epoch != epoch:
                            break
                    tid = (tid + 1) & 0xFFFF
                    regs = read_input_registers(sock, tid, 0, 28)
                    now = time.monotonic()
                    with self.lock:
                        if self.epoch != epoch:
                            break
                        self.regs, self.regs_t = regs, now
                        self.reads += 1
                        if regs[REG_HEARTBEAT] != last_hb:
                            if last_change is not None:
                                gap = (now - last_change) * 1000.0
                                if gap > self.max_gap_ms:
                                    self.max_gap_ms = gap
                                    self.max_gap_at = time.strftime("%H:%M:%S")
                            last_hb, last_change = regs[REG_HEARTBEAT], now
                    time.sleep(self.period_s)
            except (OSError, ConnectionError):
                with self.lock:
                    if self.epoch == epoch:
                        self.failures += 1
            finally:
                sock.close()


# --- Misbehaving clients ------------------------------------------------------------------


def slowloris(port, duration_s=4.0):
    """A valid read request trickled one byte per second: the server must drop it (a request
    must arrive whole within 1 s of its first byte).  Returns what happened, in words, and
    whether it is what the map promises."""
    request = mbap(0x5101, struct.pack(">BHH", 4, 0, 10))
    start = time.monotonic()
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=1.0) as s:
            for i, b in enumerate(request):
                if time.monotonic() - start > duration_s:
                    break
                try:
                    s.sendall(bytes([b]))
                except OSError:
                    return f"dropped after {time.monotonic() - start:.1f} s (send failed at byte {i})", True
                s.settimeout(1.0)
                try:
                    if s.recv(64) == b"":
                        return f"dropped after {time.monotonic() - start:.1f} s at byte {i + 1}", True
                except socket.timeout:
                    pass
                except OSError:
                    return f"dropped after {time.monotonic() - start:.1f} s (reset)", True
    except OSError as e:
        return f"could not connect: {e}", False
    return f"still connected after {duration_s:.0f} s of one byte per second", False


def garbage(port, rng):
    """Random bytes: the server may answer exceptions, must close on a broken MBAP header and
    must never hang the good client (that is the heartbeat gap's job to show)."""
    blob = bytes(rng.randrange(256) for _ in range(rng.randrange(64, 512)))
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=2.0) as s:
            try:
                s.sendall(blob)
                end = time.monotonic() + 3.0
                got = 0
                while time.monotonic() < end:
                    chunk = s.recv(512)
                    if not chunk:
                        return f"{len(blob)} random bytes: closed by the server ({got} bytes back)", True
                    got += len(chunk)
            except socket.timeout:
                return f"{len(blob)} random bytes: left open and silent (idle timeout applies)", True
            except OSError:
                return f"{len(blob)} random bytes: connection reset by the server", True
    except OSError as e:
        return f"could not connect: {e}", False
    return f"{len(blob)} random bytes: still answering after 3 s", True


def function_0x17(port):
    """Read/write multiple registers (0x17) is not served: exception 01 is the answer, and the
    connection stays usable for a normal read after it."""
    pdu = struct.pack(">BHHHHB", 0x17, 0, 2, 24, 1, 2) + struct.pack(">H", 0)
    try:
        with socket.create_connection(("127.0.0.1", port), timeout=2.0) as s:
            s.sendall(mbap(0x1717, pdu))
            tid, reply = recv_reply(s)
            ok = tid == 0x1717 and reply == bytes([0x97, 0x01])
            regs = read_input_registers(s, 0x1718, 0, 1)
            return (f"0x17 answered {reply.hex()} (exception 01 expected); a read after it gave "
                    f"map_version {regs[0]}"), ok and regs[0] == 2
    except (OSError, ConnectionError) as e:
        return f"0x17: {e}", False


def misbehave(kind, port, seed):
    rng = random.Random(seed)
    if kind == "panel_slowloris":
        return slowloris(port)
    if kind == "panel_garbage":
        return garbage(port, rng)
    return function_0x17(port)
