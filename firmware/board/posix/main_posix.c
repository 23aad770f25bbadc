/* impasto-fw-sim: the firmware core as a Linux process.
 *   impasto-fw-sim --link unix:PATH|tcp:PORT|pty [--control PATH] [--reset-cause N]
 * tcp:0 picks a free loopback port; the chosen port ("tcp 127.0.0.1:N") and the pty's
 * path ("pty /dev/pts/N") are printed on stdout.
 * The link socket carries the wire protocol (one host at a time; a new connection replaces
 * the old one).  The control socket takes one text command per line and answers one line:
 *   get | door open|closed | xsync never|DELAY_US | current MA_PER_LAMP | reset [CAUSE] | quit
 * "get" prints: lamps=0xNNN trigger=B door=B state=N reason=N pulses=N writes=N */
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
  if (bind(fd, (struct sockaddr*)&addr, sizeof addr) != 0 || listen(fd, 2) != 0) return -1;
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

static void Control(fw_core* core, int fd, char* line, uint32_t now) {
  char reply[160];
  int arg = 0;
  if (strcmp(line, "get") == 0) {
    snprintf(reply, sizeof reply,
             "lamps=0x%03x trigger=%d door=%d state=%d reason=%d pulses=%u writes=%u\n",
             g_pins.lamps, g_pins.trigger, g_pins.door_open, (int)fw_core_state(core),
             core->shutdown_reason, g_pins.trigger_pulses, g_pins.lamp_writes);
  } else if (strcmp(line, "door open") == 0 || strcmp(line, "door closed") == 0) {
    g_pins.door_open = line[5] == 'o';
    snprintf(reply, sizeof reply, "ok\n");
  } else if (strcmp(line, "xsync never") == 0) {
    g_pins.xsync_delay_us = -1;
    snprintf(reply, sizeof reply, "ok\n");
  } else if (sscanf(line, "xsync %d", &arg) == 1 && arg >= 0) {
    g_pins.xsync_delay_us = arg;
    snprintf(reply, sizeof reply, "ok\n");
  } else if (sscanf(line, "current %d", &arg) == 1 && arg >= 0 && arg <= 65535) {
    g_pins.ma_per_lamp = (uint16_t)arg;
    snprintf(reply, sizeof reply, "ok\n");
  } else if (strncmp(line, "reset", 5) == 0) {
    /* A simulated MCU reset: all state lost, STARTING with the given cause. */
    if (sscanf(line, "reset %d", &arg) != 1) arg = IMPASTO_RESET_SOFTWARE;
    fw_core_init(core, IMPASTO_BOARD_POSIX, (uint8_t)arg, now);
    snprintf(reply, sizeof reply, "ok\n");
  } else if (strcmp(line, "quit") == 0) {
    g_stop = 1;
    snprintf(reply, sizeof reply, "ok\n");
  } else {
    snprintf(reply, sizeof reply, "error: unknown control command '%.80s'\n", line);
  }
  if (write(fd, reply, strlen(reply)) < 0) return;
}

int main(int argc, char** argv) {
  const char* link = NULL;
  const char* control = NULL;
  int reset_cause = IMPASTO_RESET_POWER_ON;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (strcmp(argv[i], "--link") == 0) link = argv[i + 1];
    else if (strcmp(argv[i], "--control") == 0) control = argv[i + 1];
    else if (strcmp(argv[i], "--reset-cause") == 0) reset_cause = atoi(argv[i + 1]);
    else {
      fprintf(stderr, "impasto-fw-sim: unknown option %s\n", argv[i]);
      return 2;
    }
  }
  if (link == NULL) {
    fprintf(stderr, "usage: impasto-fw-sim --link unix:PATH|tcp:PORT|pty [--control PATH]\n");
    return 2;
  }
  signal(SIGINT, OnSignal);
  signal(SIGTERM, OnSignal);
  signal(SIGPIPE, SIG_IGN);
  int link_listen = -1;
  if (strncmp(link, "unix:", 5) == 0) link_listen = ListenUnix(link + 5);
  else if (strncmp(link, "tcp:", 4) == 0) link_listen = ListenTcp(atoi(link + 4));
  else if (strcmp(link, "pty") == 0) g_pins.link_fd = OpenPty();
  if (link_listen < 0 && g_pins.link_fd < 0) {
    fprintf(stderr, "impasto-fw-sim: cannot open link %s\n", link);
    return 1;
  }
  int control_listen = control ? ListenUnix(control) : -1;
  if (control && control_listen < 0) {
    fprintf(stderr, "impasto-fw-sim: cannot open control socket %s\n", control);
    return 1;
  }
  int control_fd = -1;
  char line[128];
  size_t line_len = 0;
  static fw_core core; /* static: the same no-heap, fixed-RAM layout as on the MCU */
  fw_core_init(&core, IMPASTO_BOARD_POSIX, (uint8_t)reset_cause, board_now_ticks());
  while (!g_stop) {
    struct pollfd fds[4];
    int n = 0;
    int i_link_listen = -1, i_link = -1, i_ctl_listen = -1, i_ctl = -1;
#define WATCH(fd, index)                            \
  if ((fd) >= 0) {                                  \
    (index) = n;                                    \
    fds[n++] = (struct pollfd){(fd), POLLIN, 0};    \
  }
    WATCH(link_listen, i_link_listen);
    WATCH(g_pins.link_fd, i_link);
    WATCH(control_listen, i_ctl_listen);
    WATCH(control_fd, i_ctl);
#undef WATCH
    /* 1 ms: the sim's scheduling granularity (the MCU loop spins much faster). */
    if (poll(fds, (nfds_t)n, 1) < 0) continue;
    uint32_t now = board_now_ticks();
    if (i_link_listen >= 0 && (fds[i_link_listen].revents & POLLIN)) {
      int fd = accept(link_listen, NULL, NULL);
      if (fd >= 0) {
        fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK); /* a stalled host never blocks us */
        if (g_pins.link_fd >= 0) close(g_pins.link_fd);
        g_pins.link_fd = fd;
      }
    }
    if (i_link >= 0 && (fds[i_link].revents & (POLLIN | POLLHUP | POLLERR))) {
      uint8_t buf[256];
      ssize_t got = read(g_pins.link_fd, buf, sizeof buf);
      if (got > 0) {
        fw_core_rx(&core, buf, (uint32_t)got, now);
      } else if (link_listen >= 0 && (got == 0 || (errno != EAGAIN && errno != EINTR))) {
        close(g_pins.link_fd); /* host gone; the heartbeat rule decides what that means */
        g_pins.link_fd = -1;
      }
    }
    if (i_ctl_listen >= 0 && (fds[i_ctl_listen].revents & POLLIN)) {
      int fd = accept(control_listen, NULL, NULL);
      if (fd >= 0) {
        if (control_fd >= 0) close(control_fd);
        control_fd = fd;
        line_len = 0;
      }
    }
    if (i_ctl >= 0 && (fds[i_ctl].revents & (POLLIN | POLLHUP | POLLERR))) {
      char c;
      ssize_t got = read(control_fd, &c, 1);
      if (got <= 0) {
        close(control_fd);
        control_fd = -1;
      } else if (c == '\n') {
        line[line_len] = '\0';
        Control(&core, control_fd, line, now);
        line_len = 0;
      } else if (line_len + 1 < sizeof line) {
        line[line_len++] = c;
      }
    }
    fw_core_poll(&core, board_now_ticks());
  }
  board_set_lamps(0);
  board_set_trigger(false);
  if (g_pty_slave >= 0) close(g_pty_slave);
  if (control) unlink(control);
  if (strncmp(link, "unix:", 5) == 0) unlink(link + 5);
  return 0;
}
