/* impasto-fw-sim: the firmware core as a Linux process.
 *   impasto-fw-sim --link unix:PATH|tcp:PORT|pty [--control PATH] [--reset-cause N]
 *                  [--persist FILE]
 * tcp:0 picks a free loopback port; the chosen port ("tcp 127.0.0.1:N") and the pty's
 * path ("pty /dev/pts/N") are printed on stdout.  --persist keeps the memory that survives
 * a reset (BKPSRAM on the board) in FILE across runs, as a backup battery would.
 * The link socket carries the wire protocol (one host at a time; a new connection replaces
 * the old one).  The control socket serves up to CONTROL_CONNS connections at once (a test
 * and a simulated camera polling `get` must not cut each other off; past that the oldest
 * is closed).  Each takes one text command per line and answers one line,
 * "ok", "error: ..." or, for get, the fields below:
 *   get                      the pins and the core's state, one line (below)
 *   door open|closed         the door interlock
 *   xsync DELAY_US [LEN_US]  the contact closes DELAY_US after each trigger edge and
 *                            releases LEN_US later (default 2000, 50000)
 *   xsync never|stuck|norelease  no contact / always closed, no edges / closes, never opens
 *   xsync skip N             the next N trigger edges get no contact (then as before)
 *   current MA_PER_LAMP      the current each lit lamp draws (default 6250)
 *   stuck LAMP|none          LAMP (0-8) lit whatever the mask while the relay is on (a
 *                            shorted MOSFET); repeat for more; none clears them all
 *   reset [CAUSE]            an MCU reset with that reset cause (default 3, software)
 *   brownout                 an MCU reset with cause 5 (brown-out)
 *   hang MS                  the core is neither polled nor fed bytes for MS ms (the relay
 *                            drops); past 500 ms the watchdog resets it 500 ms in (cause 4)
 *   link drop|dup|reorder|corrupt RATE   per-frame fault, both directions (RATE 0-1; 0 off)
 *   link off                 every link fault off
 *   seed N                   reseeds the fault generator (default 1)
 *   quit
 * "get" prints: lamps=0xNNN trigger=B door=B state=N reason=N pulses=N writes=N relay=B
 *   current=MA stuck=0xNNN hung=B drop=N dup=N reorder=N corrupt=N lit=0xNNN power=B
 *   tx_dropped=N trig_lit=0xNNN trig_ticks=N xsync_skip=N
 * (lamps: commanded; lit: physically lit; relay: the master lamp power now; power: whether
 * the core enables it; reason: the latched shutdown reason; pulses: trigger pulses;
 * writes: lamp writes; drop..corrupt: faults injected so far; tx_dropped: frames the host's
 * socket had no room for; trig_lit: the lamps lit at the last trigger rising edge, at tick
 * trig_ticks (the board clock: CLOCK_MONOTONIC microseconds, wrapping at 2^32); xsync_skip:
 * trigger edges still to be missed.) */
#define _XOPEN_SOURCE 700
#define _DEFAULT_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <termios.h>
#include <unistd.h>

#include "firmware/board/posix/board_posix.h"
#include "firmware/board/posix/sim_posix.h"
#include "firmware/core/board.h"
#include "firmware/core/core.h"

static volatile sig_atomic_t g_stop = 0;
static int g_pty_slave = -1;
static void OnSignal(int sig) { (void)sig; g_stop = 1; }

/* Binds and listens under a temporary name, then renames it into place: whoever sees the
 * path can connect at once (no window between bind() and listen()). */
static int ListenUnix(const char* path) {
  int fd = socket(AF_UNIX, SOCK_STREAM, 0);
  struct sockaddr_un addr;
  memset(&addr, 0, sizeof addr);
  addr.sun_family = AF_UNIX;
  if (fd < 0 || strlen(path) + 4 >= sizeof addr.sun_path) return -1;
  snprintf(addr.sun_path, sizeof addr.sun_path, "%s.tmp", path);
  unlink(addr.sun_path);
  if (bind(fd, (struct sockaddr*)&addr, sizeof addr) != 0 || listen(fd, 8) != 0) return -1;
  if (rename(addr.sun_path, path) != 0) return -1;
  return fd;
}

static int ListenTcp(int port) {
  int fd = socket(AF_INET, SOCK_STREAM, 0);
  int one = 1;
  setsockopt(fd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
  struct sockaddr_in addr;
  memset(&addr, 0, sizeof addr);
  addr.sin_family = AF_INET;
  addr.sin_port = htons((uint16_t)port);
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK); /* loopback only: no booth on the LAN */
  if (fd < 0 || bind(fd, (struct sockaddr*)&addr, sizeof addr) != 0 || listen(fd, 2) != 0) {
    return -1;
  }
  socklen_t len = sizeof addr; /* port 0 picks a free port: say which */
  getsockname(fd, (struct sockaddr*)&addr, &len);
  printf("tcp 127.0.0.1:%d\n", ntohs(addr.sin_port));
  fflush(stdout);
  return fd;
}

static int OpenPty(void) {
  int fd = posix_openpt(O_RDWR | O_NOCTTY | O_NONBLOCK);
  if (fd < 0 || grantpt(fd) != 0 || unlockpt(fd) != 0) return -1;
  /* Raw mode on the slave side now: in the default cooked mode its line discipline would
   * echo our own frames back to us until the host configured the port. */
  int slave = open(ptsname(fd), O_RDWR | O_NOCTTY);
  if (slave < 0) return -1;
  struct termios tio;
  if (tcgetattr(slave, &tio) != 0) return -1;
  cfmakeraw(&tio);
  if (tcsetattr(slave, TCSANOW, &tio) != 0) return -1;
  printf("pty %s\n", ptsname(fd));
  fflush(stdout);
  g_pty_slave = slave; /* kept open so the master never sees a hang-up between hosts */
  return fd;
}

/* Bytes from the host, whole frames after the link's faults. */
static void DeliverToCore(void* ctx, const uint8_t* data, size_t len, uint32_t now) {
  fw_core_rx((fw_core*)ctx, data, (uint32_t)len, now);
}

/* The control connection: lines are gathered across reads; an over-long one is answered
 * with an error rather than run cut short. */
typedef struct {
  int fd;
  char line[128];
  size_t len;
  bool overlong;
  uint32_t accepted; /* order of acceptance: the oldest goes when all are in use */
} control_conn;
#define CONTROL_CONNS 4

/* Returns false when the peer has gone. */
static bool ServiceControl(control_conn* cc, posix_sim* sim) {
  char buf[256];
  ssize_t got = read(cc->fd, buf, sizeof buf);
  if (got < 0 && (errno == EINTR || errno == EAGAIN)) return true;
  if (got <= 0) return false;
  for (ssize_t i = 0; i < got; i++) {
    if (buf[i] != '\n') {
      if (cc->len + 1 < sizeof cc->line) cc->line[cc->len++] = buf[i];
      else cc->overlong = true;
      continue;
    }
    char reply[512];
    cc->line[cc->len] = '\0';
    if (cc->overlong) {
      snprintf(reply, sizeof reply, "error: command longer than %zu bytes\n",
               sizeof cc->line - 1);
    } else {
      posix_control(sim, cc->line, board_now_ticks(), reply, sizeof reply);
    }
    cc->len = 0;
    cc->overlong = false;
    if (write(cc->fd, reply, strlen(reply)) < 0) return false;
  }
  return true;
}

int main(int argc, char** argv) {
  const char* link = NULL;
  const char* control = NULL;
  const char* persist = NULL;
  int reset_cause = IMPASTO_RESET_POWER_ON;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (strcmp(argv[i], "--link") == 0) link = argv[i + 1];
    else if (strcmp(argv[i], "--control") == 0) control = argv[i + 1];
    else if (strcmp(argv[i], "--reset-cause") == 0) reset_cause = atoi(argv[i + 1]);
    else if (strcmp(argv[i], "--persist") == 0) persist = argv[i + 1];
    else {
      fprintf(stderr, "impasto-fw-sim: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  if (link == NULL) {
    fprintf(stderr, "usage: impasto-fw-sim --link unix:PATH|tcp:PORT|pty [--control PATH] "
                    "[--reset-cause N] [--persist FILE]\n");
    return 2;
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  signal(SIGPIPE, SIG_IGN);
  int link_listen = -1;
  if (strncmp(link, "unix:", 5) == 0) link_listen = ListenUnix(link + 5);
  else if (strncmp(link, "tcp:", 4) == 0) link_listen = ListenTcp(atoi(link + 4));
  else if (strcmp(link, "pty") == 0) posix_link_attach(OpenPty());
  if (link_listen < 0 && g_pins.link_fd < 0) {
    fprintf(stderr, "impasto-fw-sim: cannot open link %s\n", link);
    return 1;
  }
  int control_listen = control ? ListenUnix(control) : -1;
  if (control && control_listen < 0) {
    fprintf(stderr, "impasto-fw-sim: cannot open control socket %s\n", control);
    return 1;
  }
  control_conn cc[CONTROL_CONNS];
  for (int k = 0; k < CONTROL_CONNS; k++) cc[k] = (control_conn){.fd = -1};
  uint32_t accepted = 0;
  static fw_core core; /* static: the same no-heap, fixed-RAM layout as on the MCU */
  posix_sim sim = {.core = &core};
  posix_persist_load(persist);
  fw_core_init(&core, IMPASTO_BOARD_POSIX, (uint8_t)reset_cause, board_now_ticks());
  uint32_t last_save_ticks = board_now_ticks();
  while (!g_stop && !sim.quit) {
    struct pollfd fds[3 + CONTROL_CONNS];
    int n = 0;
    int i_link_listen = -1, i_link = -1, i_ctl_listen = -1;
    int i_ctl[CONTROL_CONNS];
    /* A hung core reads nothing: the host's bytes wait in the kernel's socket buffer (and
     * a hang-up is noticed after the hang, not spun on). */
    short link_events =
        (short)((sim.hung ? 0 : POLLIN) | (posix_link_tx_pending() ? POLLOUT : 0));
    int link_fd = link_events != 0 ? g_pins.link_fd : -1;
#define WATCH(fd, index, events)                       \
  if ((fd) >= 0) {                                     \
    (index) = n;                                       \
    fds[n++] = (struct pollfd){(fd), (events), 0};     \
  }
    WATCH(link_listen, i_link_listen, POLLIN);
    WATCH(link_fd, i_link, link_events);
    WATCH(control_listen, i_ctl_listen, POLLIN);
    for (int k = 0; k < CONTROL_CONNS; k++) {
      i_ctl[k] = -1;
      WATCH(cc[k].fd, i_ctl[k], POLLIN);
    }
#undef WATCH
    /* 1 ms: the sim's scheduling granularity (the MCU loop spins much faster). */
    if (poll(fds, (nfds_t)n, 1) < 0) continue;
    uint32_t now = board_now_ticks();
    if (i_link_listen >= 0 && (fds[i_link_listen].revents & POLLIN)) {
      int fd = accept(link_listen, NULL, NULL);
      if (fd >= 0) {
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); /* a stalled host never blocks us */
        if (g_pins.link_fd >= 0) close(g_pins.link_fd);
        posix_link_attach(fd);
        i_link = -1; /* its revents were the old connection's */
      }
    }
    if (i_link >= 0 && !sim.hung && (fds[i_link].revents & (POLLIN | POLLHUP | POLLERR))) {
      uint8_t buf[256];
      ssize_t got = read(g_pins.link_fd, buf, sizeof buf);
      if (got > 0) {
        posix_link_rx(buf, (size_t)got, now, DeliverToCore, &core);
      } else if (link_listen >= 0 && (got == 0 || (errno != EAGAIN && errno != EINTR))) {
        close(g_pins.link_fd); /* host gone; the heartbeat rule decides what that means */
        posix_link_attach(-1);
      }
    }
    if (i_ctl_listen >= 0 && (fds[i_ctl_listen].revents & POLLIN)) {
      int fd = accept(control_listen, NULL, NULL);
      if (fd >= 0) {
        int slot = 0; /* a free one, else the oldest */
        for (int k = 0; k < CONTROL_CONNS; k++) {
          if (cc[k].fd < 0) {
            slot = k;
            break;
          }
          if (cc[k].accepted - cc[slot].accepted > 0x80000000u) slot = k;
        }
        if (cc[slot].fd >= 0) close(cc[slot].fd);
        cc[slot] = (control_conn){.fd = fd, .accepted = accepted++};
        i_ctl[slot] = -1; /* its revents were the old connection's */
      }
    }
    for (int k = 0; k < CONTROL_CONNS; k++) {
      if (i_ctl[k] >= 0 && (fds[i_ctl[k]].revents & (POLLIN | POLLHUP | POLLERR)) &&
          !ServiceControl(&cc[k], &sim)) {
        close(cc[k].fd);
        cc[k].fd = -1;
      }
    }
    now = board_now_ticks();
    posix_sim_step(&sim, now);
    posix_link_service(now, !sim.hung, DeliverToCore, &core);
    if (!sim.hung) fw_core_poll(&core, board_now_ticks());
    if (persist != NULL && now - last_save_ticks >= 100000u) {
      /* Every 100 ms at most: a killed sim loses at most the last 100 ms of dose. */
      if (!posix_persist_save(persist)) {
        fprintf(stderr, "impasto-fw-sim: cannot save %s: %s\n", persist, strerror(errno));
      }
      last_save_ticks = now;
    }
  }
  board_set_lamps(0);
  board_set_trigger(false);
  board_lamp_power(false);
  if (persist != NULL && !posix_persist_save(persist)) {
    fprintf(stderr, "impasto-fw-sim: cannot save %s: %s\n", persist, strerror(errno));
  }
  if (g_pty_slave >= 0) close(g_pty_slave);
  if (control) unlink(control);
  if (strncmp(link, "unix:", 5) == 0) unlink(link + 5);
  return 0;
}
