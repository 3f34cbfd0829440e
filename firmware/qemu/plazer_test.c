// SPDX-License-Identifier: MIT
/*
 * In-VM test of /dev/plazer (static armhf binary, run by the initrd's /init under qemu-system-arm).
 *
 * The device node is backed by plain RAM that /init seeds with busybox devmem before insmod (see
 * run-qemu-test.sh), so the register window reads back what was last written: these phases test the
 * driver's plumbing and its argument checking, not the image pipeline (that is the firmware-in-the-loop
 * test's job):
 *   timeout  STATUS seeded without DONE: every bad-argument case, ETIMEDOUT, concurrency, open/close churn
 *   data     STATUS seeded with DONE and the results windows with a pattern: PROCESS and RESULTS data path,
 *            the frame records of read() and poll()
 *   unbind   unbind the platform device while a file is open (and a reader is blocked)
 * Prints "ok <what>" / "FAIL <what>" lines and "plazer_test <phase>: N passed, N failed".
 */
#include <errno.h>
#include <poll.h>
#include <pthread.h>
#include <sched.h>
#include <signal.h>
#include <fcntl.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include "libplazer.h"
#include "plazer.h"
#include "plazer_regs.h"

static int passed, failed;

static void check(int cond, const char *what)
{
	if (cond) {
		passed++;
		printf("ok %s\n", what);
	} else {
		failed++;
		printf("FAIL %s (errno %d %s)\n", what, errno, strerror(errno));
	}
	fflush(stdout);
}

/* ioctl must fail with exactly `err` */
static void check_errno(int fd, unsigned long cmd, void *arg, int err, const char *what)
{
	int r;

	errno = 0;
	r = ioctl(fd, cmd, arg);
	if (r == -1 && errno == err) {
		passed++;
		printf("ok %s -> %s\n", what, strerror(err));
	} else {
		failed++;
		printf("FAIL %s: returned %d errno %d (%s), expected %s\n", what, r, errno, strerror(errno),
		       strerror(err));
	}
	fflush(stdout);
}

static int open_dev(int flags)
{
	int fd = open("/dev/plazer", O_RDWR | flags);

	if (fd < 0) {
		printf("FAIL open /dev/plazer: %s\n", strerror(errno));
		exit(1);
	}
	return fd;
}

#define W 16
#define H 8
static uint8_t pixels[W * H * 3];
/* one window over the whole frame: W column positions, then H row positions */
static uint16_t positions[W + H + 1];

static void good_config(struct plazer_ioc_config *c)
{
	uint32_t k[PLAZER_MAX_TAPS_ANY];
	unsigned int i;

	memset(c, 0, sizeof(*c));
	c->abi = PLAZER_IOC_ABI_VERSION;
	c->windows = 1;
	c->win_x1[0] = W;
	c->win_y1[0] = H;
	c->win_axis[0] = PLAZER_AXIS_BOTH;
	c->width = W;
	c->height = H;
	c->threshold = 77;
	c->taps = 7;
	c->shift = 10;
	c->weight_mode = 0;
	c->segment_mode = 1;
	c->min_weight = 123;
	c->channel_weights[0] = 256;
	if (plazer_kernel_from_sigma(1.5, 7, 10, k))
		exit(2);
	for (i = 0; i < 7; i++)
		c->coef[i] = (uint16_t)k[i];
}

static void good_frame(struct plazer_ioc_frame *f)
{
	memset(f, 0, sizeof(*f));
	f->abi = PLAZER_IOC_ABI_VERSION;
	f->pixels = (uintptr_t)pixels;
	f->pixels_len = sizeof(pixels);
	f->positions = (uintptr_t)positions;
	f->positions_len = W + H;
	f->timeout_ms = 200;
}

static void bad_configs(int fd)
{
	struct plazer_ioc_config c;

#define BADCFG(stmt, err, what)                                     \
	do {                                                        \
		good_config(&c);                                    \
		stmt;                                               \
		check_errno(fd, PLAZER_IOC_CONFIGURE, &c, err, what); \
	} while (0)
	BADCFG(c.width = 0, EINVAL, "configure width 0");
	BADCFG(c.height = 0, EINVAL, "configure height 0");
	BADCFG((c.width = 641, c.win_x1[0] = 641), ERANGE, "configure width above caps");
	BADCFG((c.height = 481, c.win_y1[0] = 481), ERANGE, "configure height above caps");
	BADCFG(c.abi = 1, EPROTO, "configure of another ABI version");
	BADCFG(c.windows = 0, EINVAL, "configure no window");
	BADCFG(c.windows = 5, EINVAL, "configure more windows than the ABI has");
	BADCFG((c.windows = 3, c.win_axis[1] = c.win_axis[2] = 1, c.win_x1[1] = c.win_x1[2] = 1,
		c.win_y1[1] = c.win_y1[2] = 1), ERANGE, "configure more windows than the device has");
	BADCFG(c.win_x1[0] = W + 1, EINVAL, "configure a window outside the frame");
	BADCFG(c.win_axis[0] = 0, EINVAL, "configure with every window off");
	BADCFG(c.win_axis[0] = 4, EINVAL, "configure window axis 4");
	BADCFG(c.win_x0[2] = 1, EINVAL, "configure an unused window that is not zero");
	BADCFG(c.taps = 8, EINVAL, "configure even taps");
	BADCFG(c.taps = 17, EINVAL, "configure taps above 15");
	BADCFG(c.coef[1] = 1, EINVAL, "configure asymmetric kernel");
	BADCFG(c.coef[9] = 1, EINVAL, "configure coefficient beyond taps");
	BADCFG((c.coef[0] = 4096, c.coef[6] = 4096), EINVAL, "configure coefficient above 4095");
	BADCFG(c.shift = 16, EINVAL, "configure shift 16");
	BADCFG(c.weight_mode = 2, EINVAL, "configure weight mode 2");
	BADCFG(c.segment_mode = 9, EINVAL, "configure segment mode 9");
	BADCFG(c.min_weight = 1u << 18, EINVAL, "configure min weight 2^18");
	BADCFG(c.channel_weights[2] = 257, EINVAL, "configure channel weight 257");
	BADCFG(c.pad0[1] = 1, EINVAL, "configure non-zero padding");
	BADCFG(c.reserved[3] = 1, EINVAL, "configure non-zero reserved");
#undef BADCFG
	check_errno(fd, PLAZER_IOC_CONFIGURE, NULL, EFAULT, "configure NULL pointer");
	check_errno(fd, PLAZER_IOC_CONFIGURE, (void *)16, EFAULT, "configure pointer into page 0");
	check_errno(fd, PLAZER_IOC_CONFIGURE, (void *)0xc0000000, EFAULT, "configure kernel address");
}

static void bad_frames(int fd)
{
	struct plazer_ioc_frame f;
	void *guard;
	uint8_t *edge;

#define BADFR(stmt, err, what)                                    \
	do {                                                      \
		good_frame(&f);                                   \
		stmt;                                             \
		check_errno(fd, PLAZER_IOC_PROCESS, &f, err, what); \
	} while (0)
	BADFR(f.pixels_len--, EINVAL, "process pixels_len one short");
	BADFR(f.pixels_len++, EINVAL, "process pixels_len one long");
	BADFR(f.pixels_len = 0xffffffffu, EINVAL, "process pixels_len 4 GiB");
	BADFR(f.pixels = 0, EINVAL, "process NULL pixels");
	BADFR(f.positions_len = W + H - 1, ENOSPC, "process positions buffer one short");
	BADFR(f.abi = 1, EPROTO, "process of another ABI version");
	BADFR(f.timeout_ms = 60001, EINVAL, "process timeout above 60 s");
	BADFR(f.reserved[0] = 1, EINVAL, "process non-zero reserved");
	BADFR(f.pixels = 16, EFAULT, "process pixels in page 0");
	BADFR(f.pixels = 0xbf000000u, EFAULT, "process pixels unmapped");
	BADFR(f.pixels = 0xfffff000u, EFAULT, "process pixels in kernel space");
	BADFR(f.positions = 0xffff0000u, EFAULT, "process positions in kernel space");
	/* a frame that runs off the end of its mapping into a guard page: the fault comes mid-copy */
	guard = mmap(NULL, 8192, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
	check(guard != MAP_FAILED && mprotect((char *)guard + 4096, 4096, PROT_NONE) == 0, "guard page");
	edge = (uint8_t *)guard + 4096 - sizeof(pixels) / 2;
	BADFR(f.pixels = (uintptr_t)edge, EFAULT, "process pixels crossing into a guard page");
	munmap(guard, 8192);
	check_errno(fd, PLAZER_IOC_PROCESS, NULL, EFAULT, "process NULL argument");
#undef BADFR
}

/* a read of register 0x0a of an 8-bit sensor at 0x21 */
static void good_sccb(struct plazer_ioc_sccb *sc)
{
	memset(sc, 0, sizeof(*sc));
	sc->abi = PLAZER_IOC_ABI_VERSION;
	sc->device = 0x21;
	sc->reg = 0x0a;
	sc->op = PLAZER_SCCB_READ;
}

static void good_camera(struct plazer_ioc_camera *cam)
{
	memset(cam, 0, sizeof(*cam));
	cam->abi = PLAZER_IOC_ABI_VERSION;
	cam->laser = 1;
}

/*
 * The camera ioctls on a build without a camera input (the seeded PIPE_CAPS has none): every argument
 * check answers as on a camera build, then EOPNOTSUPP; nothing reaches the registers.
 */
static void camera_ioctls(int fd)
{
	struct plazer_ioc_sccb sc;
	struct plazer_ioc_camera cam;
	struct plazer_ioc_camera_status cs;

#define BADSCCB(stmt, err, what)                                   \
	do {                                                       \
		good_sccb(&sc);                                    \
		stmt;                                              \
		check_errno(fd, PLAZER_IOC_SCCB, &sc, err, what);  \
	} while (0)
	BADSCCB((void)0, EOPNOTSUPP, "sccb read without a camera input");
	BADSCCB(sc.op = PLAZER_SCCB_WRITE, EOPNOTSUPP, "sccb write without a camera input");
	BADSCCB(sc.abi = 1, EPROTO, "sccb of another ABI version");
	BADSCCB(sc.pad0[1] = 1, EINVAL, "sccb pad0 not zero");
	BADSCCB(sc.reserved[1] = 1, EINVAL, "sccb reserved not zero");
	BADSCCB(sc.op = 2, EINVAL, "sccb op neither read nor write");
	BADSCCB(sc.wide = 2, EINVAL, "sccb wide not 0 or 1");
	BADSCCB(sc.device = 0x80, EINVAL, "sccb device address above 7 bits");
	BADSCCB(sc.reg = 0x100, EINVAL, "sccb 16-bit register of an 8-bit sensor");
	BADSCCB((sc.wide = 1, sc.reg = 0x300a), EOPNOTSUPP, "sccb 16-bit register without a camera input");
	check_errno(fd, PLAZER_IOC_SCCB, NULL, EFAULT, "sccb NULL");

#define BADCAM(stmt, err, what)                                            \
	do {                                                               \
		good_camera(&cam);                                         \
		stmt;                                                      \
		check_errno(fd, PLAZER_IOC_CAMERA_START, &cam, err, what); \
	} while (0)
	BADCAM((void)0, EOPNOTSUPP, "camera start without a camera input");
	BADCAM(cam.abi = 1, EPROTO, "camera start of another ABI version");
	BADCAM(cam.pad0 = 1, EINVAL, "camera start pad0 not zero");
	BADCAM(cam.reserved[3] = 1, EINVAL, "camera start reserved not zero");
	BADCAM(cam.format = 3, EINVAL, "camera start unknown format");
	BADCAM(cam.laser = 3, EINVAL, "camera start unknown laser mode");
	BADCAM(cam.swap = 2, EINVAL, "camera start swap not 0 or 1");
	check_errno(fd, PLAZER_IOC_CAMERA_START, NULL, EFAULT, "camera start NULL");
	check_errno(fd, PLAZER_IOC_CAMERA_STOP, NULL, EOPNOTSUPP, "camera stop without a camera input");
	check_errno(fd, PLAZER_IOC_CAMERA_STATUS, &cs, EOPNOTSUPP,
		    "camera status without a camera input");
}

static long slab_kmalloc_active(void)
{
	/* active objects of every kmalloc-* cache: a per-open leak shows as one object per open */
	FILE *f = fopen("/proc/slabinfo", "r");
	char line[512];
	long active, total = 0;

	if (!f)
		return -1;
	while (fgets(line, sizeof(line), f)) {
		char *sp = strchr(line, ' ');
		char *end;

		if (strncmp(line, "kmalloc-", 8) != 0 || !sp)
			continue;
		active = strtol(sp, &end, 10);
		if (end != sp)
			total += active;
	}
	fclose(f);
	return total;
}

static int phase_timeout(void)
{
	struct plazer_ioc_config c;
	struct plazer_ioc_frame f;
	struct plazer_ioc_status st;
	struct plazer_ioc_results rs;
	uint32_t mask, abi;
	long before, after;
	int fd, fd2, i, status;
	pid_t pid;
	struct timespec t0, t1;
	double ms;

	fd = open_dev(0);
	memset(&st, 0xff, sizeof(st));
	check(ioctl(fd, PLAZER_IOC_STATUS, &st) == 0, "status");
	check(st.abi == PLAZER_IOC_ABI_VERSION && st.id == PLAZER_ID_MAGIC && st.max_width == 640 &&
	      st.max_height == 480 && st.taps == 15 && st.windows == PLAZER_WINDOWS && st.pos_frac_bits == 6 &&
	      st.fifo_depth == 512 && st.reserved[0] == 0 && st.reserved[2] == 0, "status reports the seeded caps");
	check(plazer_pipe_caps_taps_extract(st.pipe_caps) == 15 &&
	      plazer_pipe_caps_windows_extract(st.pipe_caps) == PLAZER_WINDOWS &&
	      !(st.pipe_caps & PLAZER_PIPE_CAPS_CAMERA_MASK), "status reports PIPE_CAPS: no camera input");
	check(st.frame_version == PLAZER_FRAME_VERSION, "status reports the frame record version of read()");
	abi = 0;
	check(ioctl(fd, PLAZER_IOC_VERSION, &abi) == 0 && abi == PLAZER_IOC_ABI_VERSION, "ABI version");
	/* a caller built against ABI 1 gets EPROTO for every frame, results and status ioctl */
	check_errno(fd, PLAZER_IOC_ABI1_STATUS, &st, EPROTO, "ABI 1 status");
	check_errno(fd, PLAZER_IOC_ABI1_CONFIGURE, &c, EPROTO, "ABI 1 configure");
	check_errno(fd, PLAZER_IOC_ABI1_PROCESS, &f, EPROTO, "ABI 1 process");
	check_errno(fd, PLAZER_IOC_ABI1_RESULTS, &rs, EPROTO, "ABI 1 results");
	check_errno(fd, PLAZER_IOC_STATUS, (void *)16, EFAULT, "status into page 0");
	check_errno(fd, PLAZER_IOC_STATUS, (void *)0xc0000000u, EFAULT, "status into kernel space");

	good_frame(&f);
	check_errno(fd, PLAZER_IOC_PROCESS, &f, EINVAL, "process before configure");
	memset(&rs, 0, sizeof(rs));
	rs.abi = PLAZER_IOC_ABI_VERSION;
	rs.positions = (uintptr_t)positions;
	rs.positions_len = W + H;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EINVAL, "results before any frame");
	bad_configs(fd);
	camera_ioctls(fd);
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure");
	camera_ioctls(fd);
	bad_frames(fd);

	/* the device never raises DONE: ETIMEDOUT after about timeout_ms */
	good_frame(&f);
	clock_gettime(CLOCK_MONOTONIC, &t0);
	check_errno(fd, PLAZER_IOC_PROCESS, &f, ETIMEDOUT, "process on a device that never finishes");
	clock_gettime(CLOCK_MONOTONIC, &t1);
	ms = (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) / 1e6;
	printf("info timeout took %.0f ms for timeout_ms=200\n", ms);
	check(ms >= 190 && ms < 5000, "timeout honoured");
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EINVAL, "results after a failed frame");

	/* unknown ioctls: another magic, another number, a known number with a wrong size or direction */
	check_errno(fd, _IO('X', 1), NULL, ENOTTY, "unknown ioctl magic");
	check_errno(fd, _IO(PLAZER_IOC_MAGIC, 99), NULL, ENOTTY, "unknown ioctl number");
	check_errno(fd, _IOW(PLAZER_IOC_MAGIC, 11, uint32_t), &mask, ENOTTY, "configure with a wrong size");
	check_errno(fd, _IOR(PLAZER_IOC_MAGIC, 11, struct plazer_ioc_config), &c, ENOTTY,
		    "configure with a wrong direction");
	check_errno(fd, PLAZER_IOC_CLEAR_ERRORS, NULL, EFAULT, "clear errors NULL");
	mask = (PLAZER_ERRORS_W1C_MASK + 1u) & ~PLAZER_ERRORS_W1C_MASK; /* the first bit above the flags */
	check_errno(fd, PLAZER_IOC_CLEAR_ERRORS, &mask, EINVAL, "clear errors unknown bit");
	check(write(fd, "x", 1) == -1 && errno == EINVAL, "write() is not supported");
	check(lseek(fd, 0, SEEK_SET) == -1 && errno == ESPIPE, "lseek() is not supported");

	/* concurrency: a child holds the device for a 1.5 s frame; meanwhile O_NONBLOCK gets EAGAIN and a
	 * blocking user waits for the mutex instead of interleaving */
	pid = fork();
	if (pid == 0) {
		int cfd = open_dev(0);
		struct plazer_ioc_frame cf;

		if (ioctl(cfd, PLAZER_IOC_CONFIGURE, &c))
			_exit(3);
		good_frame(&cf);
		cf.timeout_ms = 1500;
		_exit(ioctl(cfd, PLAZER_IOC_PROCESS, &cf) == -1 && errno == ETIMEDOUT ? 0 : 4);
	}
	usleep(300000);
	fd2 = open_dev(O_NONBLOCK);
	check_errno(fd2, PLAZER_IOC_PROCESS, &f, EINVAL, "second file has its own (empty) configuration");
	check(ioctl(fd2, PLAZER_IOC_CONFIGURE, &c) == 0, "second file configures while the first runs");
	check_errno(fd2, PLAZER_IOC_PROCESS, &f, EAGAIN, "O_NONBLOCK process while another frame runs");
	check_errno(fd2, PLAZER_IOC_STATUS, &st, EAGAIN, "O_NONBLOCK status while another frame runs");
	clock_gettime(CLOCK_MONOTONIC, &t0);
	check(ioctl(fd, PLAZER_IOC_STATUS, &st) == 0, "blocking status waits for the running frame");
	clock_gettime(CLOCK_MONOTONIC, &t1);
	ms = (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) / 1e6;
	printf("info blocking status waited %.0f ms\n", ms);
	check(ms > 500, "blocking status was serialised behind the frame");
	check(waitpid(pid, &status, 0) == pid && WIFEXITED(status) && WEXITSTATUS(status) == 0,
	      "child's frame timed out on its own");
	close(fd2);

	/* open/close and configure churn must not leak */
	before = slab_kmalloc_active();
	for (i = 0; i < 3000; i++) {
		fd2 = open_dev(0);
		ioctl(fd2, PLAZER_IOC_CONFIGURE, &c);
		close(fd2);
	}
	after = slab_kmalloc_active();
	printf("info kmalloc active objects before %ld after %ld (3000 opens)\n", before, after);
	check(before > 0 && after - before < 1000, "no per-open leak");

	/* many files open at once */
	{
		int fds[64], n;

		for (n = 0; n < 64; n++)
			fds[n] = open_dev(0);
		int good = 0;

		for (n = 0; n < 64; n++)
			good += ioctl(fds[n], PLAZER_IOC_STATUS, &st) == 0 && close(fds[n]) == 0;
		check(good == 64, "64 files open at once, each works and closes");
	}
	/* last: on RAM the W1C write leaves every error bit set, which would fail the frames above */
	mask = PLAZER_ERRORS_W1C_MASK;
	check(ioctl(fd, PLAZER_IOC_CLEAR_ERRORS, &mask) == 0, "clear errors");
	check(ioctl(fd, PLAZER_IOC_RESET, NULL) == 0, "soft reset");
	close(fd);
	return failed;
}

/* bytes of a frame record with npos positions */
#define RECORD_BYTES(npos) (sizeof(struct plazer_frame_header) + sizeof(uint16_t) * (size_t)(npos))

/* one frame record of read(): the header and room for more positions than a W x H window has */
union record {
	struct plazer_frame_header h;
	uint8_t b[RECORD_BYTES(W + H + 8)];
};

static uint16_t record_position(const union record *r, unsigned int i)
{
	uint16_t v;

	memcpy(&v, r->b + RECORD_BYTES(i), sizeof(v));
	return v;
}

/* a record read() returned (n bytes) carries what RESULTS on fd returns: windows, size, positions */
static int record_is_results(int fd, const union record *r, ssize_t n)
{
	struct plazer_ioc_results rs;
	uint16_t want[W + H];
	unsigned int i, k, cols = 0, rows = 0;
	int ok;

	memset(&rs, 0, sizeof(rs));
	memset(want, 0, sizeof(want));
	rs.abi = PLAZER_IOC_ABI_VERSION;
	rs.positions = (uintptr_t)want;
	rs.positions_len = W + H;
	if (ioctl(fd, PLAZER_IOC_RESULTS, &rs))
		return 0;
	ok = r->h.version == PLAZER_FRAME_VERSION && n == (ssize_t)RECORD_BYTES(rs.positions_written) &&
	     r->h.size == (uint32_t)n && r->h.positions_written == rs.positions_written &&
	     r->h.pos_frac_bits == rs.pos_frac_bits && r->h.width == rs.width && r->h.height == rs.height &&
	     !memcmp(r->h.win_x0, rs.win_x0, sizeof(rs.win_x0)) && !memcmp(r->h.win_y0, rs.win_y0, sizeof(rs.win_y0)) &&
	     !memcmp(r->h.win_x1, rs.win_x1, sizeof(rs.win_x1)) && !memcmp(r->h.win_y1, rs.win_y1, sizeof(rs.win_y1)) &&
	     !memcmp(r->h.win_axis, rs.win_axis, sizeof(rs.win_axis));
	for (k = 0; k < PLAZER_IOC_MAX_WINDOWS; k++) {
		ok &= (k < r->h.windows) == (rs.win_axis[k] != 0);
		cols += r->h.win_cols[k];
		rows += r->h.win_rows[k];
	}
	ok &= cols + rows == r->h.positions_written;
	ok &= r->h.source == PLAZER_FRAME_SOURCE_HOST;
	for (k = 0; k < 3; k++)
		ok &= r->h.reserved[k] == 0;
	for (i = 0; ok && i < rs.positions_written; i++)
		ok &= record_position(r, i) == want[i];
	return ok;
}

static int poll_in(int fd, int timeout_ms)
{
	struct pollfd p = { .fd = fd, .events = POLLIN | POLLRDNORM };

	return poll(&p, 1, timeout_ms) == 1 ? p.revents : 0;
}

/* read() must fail with exactly err */
static void check_read_errno(int fd, void *buf, size_t len, int err, const char *what)
{
	ssize_t n;

	errno = 0;
	n = read(fd, buf, len);
	if (n == -1 && errno == err) {
		passed++;
		printf("ok %s -> %s\n", what, strerror(err));
	} else {
		failed++;
		printf("FAIL %s: returned %zd errno %d (%s), expected %s\n", what, n, errno, strerror(errno),
		       strerror(err));
	}
	fflush(stdout);
}

struct frame_job {
	int fd;
	unsigned int delay_us;
	int rc;
};

/* PROCESS a frame on job->fd after job->delay_us, as another program feeding the device would */
static void *process_later(void *arg)
{
	struct frame_job *job = arg;
	struct plazer_ioc_frame f;

	usleep(job->delay_us);
	good_frame(&f);
	f.positions = 0;
	f.positions_len = 0;
	job->rc = ioctl(job->fd, PLAZER_IOC_PROCESS, &f);
	return NULL;
}

struct read_job {
	int fd;
	union record *rec;
	ssize_t n;
	int err;
};

static void *read_blocking(void *arg)
{
	struct read_job *job = arg;

	errno = 0;
	job->n = read(job->fd, job->rec, sizeof(*job->rec));
	job->err = errno;
	return NULL;
}

static void on_alarm(int sig)
{
	(void)sig;
}

/*
 * read() and poll(): every frame PROCESS finishes (on any file) waits on each open file as one
 * record, the header and the positions RESULTS returns; a file gets it once, whole or not at all.
 */
static void read_frames(void)
{
	static union record rec, rec2;
	const size_t whole = RECORD_BYTES(W + H);
	struct plazer_ioc_config c;
	struct plazer_ioc_frame f;
	struct plazer_ioc_results rs;
	struct frame_job job;
	struct read_job rj;
	struct sigaction sa;
	struct itimerval it;
	struct timespec t0, t1;
	pthread_t th, th2;
	unsigned int i;
	uint32_t seq;
	ssize_t n;
	int fd, fdn, fdb, ok, ev;
	void *guard;

	fd = open_dev(0);
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "read: configure");
	/* the frames of phase data finished before these files were opened: nothing waits on them */
	fdn = open_dev(O_NONBLOCK);
	fdb = open_dev(0);
	check(poll_in(fdn, 0) == 0, "poll() of a new file: no frame waiting");
	check_read_errno(fdn, &rec, sizeof(rec), EAGAIN, "O_NONBLOCK read() with no frame waiting");
	check(poll_in(fdn, 100) == 0, "poll() with a 100 ms timeout and no frame: times out");

	/* another thread runs the frame; this one waits in poll() until it is done */
	job.fd = fd;
	job.delay_us = 200000;
	job.rc = -1;
	clock_gettime(CLOCK_MONOTONIC, &t0);
	check(pthread_create(&th, NULL, process_later, &job) == 0, "frame thread started");
	ev = poll_in(fdn, 5000);
	clock_gettime(CLOCK_MONOTONIC, &t1);
	pthread_join(th, NULL);
	printf("info poll() returned after %.0f ms (frame started after 200 ms)\n",
	       (double)(t1.tv_sec - t0.tv_sec) * 1e3 + (double)(t1.tv_nsec - t0.tv_nsec) / 1e6);
	check(job.rc == 0, "the frame thread's PROCESS");
	check(ev == (POLLIN | POLLRDNORM), "poll() reports POLLIN | POLLRDNORM once the frame finished");
	check(poll_in(fdb, 0) == (POLLIN | POLLRDNORM) && poll_in(fd, 0) == (POLLIN | POLLRDNORM),
	      "the frame waits on every open file, the one that ran it too");

	/* too small by one position: EINVAL, nothing copied, the frame still waiting */
	memset(&rec, 0xee, sizeof(rec));
	check_read_errno(fdn, &rec, whole - 2, EINVAL, "read() into a buffer one position short");
	check_read_errno(fdn, &rec, sizeof(rec.h), EINVAL, "read() into a buffer for the header alone");
	check_read_errno(fdn, (void *)16, sizeof(rec), EFAULT, "read() into page 0");
	for (ok = 1, i = 0; i < sizeof(rec); i++)
		ok &= rec.b[i] == 0xee;
	check(ok, "a refused read() wrote nothing");
	check(poll_in(fdn, 0) == (POLLIN | POLLRDNORM), "the frame is still waiting after the refused reads");

	n = read(fdn, &rec, sizeof(rec));
	check(n == (ssize_t)whole, "read() returns the whole record: header and W + H positions");
	check(record_is_results(fd, &rec, n), "read() returns the frame RESULTS returns");
	for (ok = 1, i = 0; i < W; i++)
		ok &= record_position(&rec, i) == (uint16_t)(0x1000 + i);
	for (i = 0; i < H; i++)
		ok &= record_position(&rec, W + i) == (uint16_t)(0x2000 + i);
	check(ok, "the record's positions are window 0's column then row areas");
	check(rec.h.sequence != 0 && rec.h.frame_count == 0x55 && rec.h.errors == 0 && rec.h.windows == 1 &&
	      rec.h.win_cols[0] == W && rec.h.win_rows[0] == H && rec.h.win_axis[1] == 0 && rec.h.win_cols[1] == 0 &&
	      rec.h.pos_frac_bits == 6, "record header: sequence, frame count, errors, windows");
	check(rec.b[whole] == 0xee, "nothing written past the record");
	seq = rec.h.sequence;
	check(poll_in(fdn, 0) == 0, "poll() after the read: nothing waiting");
	check_read_errno(fdn, &rec, sizeof(rec), EAGAIN, "a second O_NONBLOCK read() of the same frame");
	n = read(fd, &rec2, sizeof(rec2));
	check(n == (ssize_t)whole && rec2.h.sequence == seq && !memcmp(&rec, &rec2, whole),
	      "the file that ran the frame reads the same record");

	/* a reader blocked in read() before the frame gets it when the frame finishes */
	job.rc = -1;
	rj.fd = fdb;
	rj.rec = &rec2;
	check(read(fdb, &rec2, sizeof(rec2)) == (ssize_t)whole, "the blocking file takes the waiting frame");
	check(pthread_create(&th2, NULL, read_blocking, &rj) == 0, "reader thread started");
	check(pthread_create(&th, NULL, process_later, &job) == 0, "frame thread started");
	pthread_join(th, NULL);
	pthread_join(th2, NULL);
	check(job.rc == 0 && rj.n == (ssize_t)whole && rec2.h.sequence == seq + 1 &&
	      record_is_results(fd, &rec2, rj.n), "a blocking read() returns the next frame once it finishes");

	/* two frames before a read: the newest, its sequence telling one was missed */
	check(read(fdn, &rec, sizeof(rec)) == (ssize_t)whole && rec.h.sequence == seq + 1, "catch up");
	good_frame(&f);
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "first of two frames");
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "second of two frames");
	n = read(fdn, &rec, sizeof(rec));
	check(n == (ssize_t)whole && rec.h.sequence == seq + 3, "read() after two frames returns the newest");
	check_read_errno(fdn, &rec, sizeof(rec), EAGAIN, "and only that one");

	/* a columns window over part of the frame: its six columns, no rows */
	c.win_x0[0] = 3;
	c.win_x1[0] = 9;
	c.win_axis[0] = PLAZER_AXIS_COLS;
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure a columns window");
	good_frame(&f);
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "process a columns window");
	n = read(fdn, &rec, sizeof(rec));
	for (ok = 1, i = 0; i < 6; i++)
		ok &= record_position(&rec, i) == (uint16_t)(0x1003 + i);
	check(n == (ssize_t)RECORD_BYTES(6) && rec.h.win_cols[0] == 6 && rec.h.win_rows[0] == 0 &&
	      rec.h.win_x0[0] == 3 && record_is_results(fd, &rec, n) && ok,
	      "read() of a columns window: its columns 3..8 only");
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure the whole frame again");

	/* a frame that faults half way leaves nothing waiting, and RESULTS has nothing either */
	guard = mmap(NULL, 8192, PROT_READ | PROT_WRITE, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);
	check(guard != MAP_FAILED && mprotect((char *)guard + 4096, 4096, PROT_NONE) == 0, "guard page");
	good_frame(&f);
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "a frame waiting");
	f.pixels = (uintptr_t)((uint8_t *)guard + 4096 - sizeof(pixels) / 2);
	check_errno(fd, PLAZER_IOC_PROCESS, &f, EFAULT, "process pixels crossing into a guard page");
	munmap(guard, 8192);
	check(poll_in(fdn, 0) == 0, "poll() after a frame that faulted: nothing waiting");
	check_read_errno(fdn, &rec, sizeof(rec), EAGAIN, "O_NONBLOCK read() after a frame that faulted");
	memset(&rs, 0, sizeof(rs));
	rs.abi = PLAZER_IOC_ABI_VERSION;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EINVAL, "results after a frame that faulted");

	/* a reset drops the waiting frame too */
	good_frame(&f);
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0 && poll_in(fdn, 0) == (POLLIN | POLLRDNORM), "a frame waiting");
	check(ioctl(fd, PLAZER_IOC_RESET, NULL) == 0, "soft reset");
	check(poll_in(fdn, 0) == 0, "poll() after a reset: nothing waiting");

	/* a signal ends a blocking read() with no frame: EINTR for a handler without SA_RESTART */
	memset(&sa, 0, sizeof(sa));
	sa.sa_handler = on_alarm;
	sigemptyset(&sa.sa_mask);
	check(sigaction(SIGALRM, &sa, NULL) == 0, "SIGALRM handler");
	memset(&it, 0, sizeof(it));
	it.it_value.tv_usec = 200000;
	check(setitimer(ITIMER_REAL, &it, NULL) == 0, "timer");
	check_read_errno(fdb, &rec, sizeof(rec), EINTR, "a signal during a blocking read()");

	/* leave a finished frame for the register checks of /init */
	good_frame(&f);
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "process works again");
	close(fdb);
	close(fdn);
	close(fd);
}

static void race(void);

static int phase_data(void)
{
	struct plazer_ioc_config c;
	struct plazer_ioc_frame f;
	struct plazer_ioc_results rs;
	unsigned int i;
	int ok;
	FILE *out;
	int fd;

	for (i = 0; i < sizeof(pixels); i++)
		pixels[i] = (uint8_t)(i * 7 + 3);
	fd = open_dev(0);
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure");
	good_frame(&f);
	memset(positions, 0xee, sizeof(positions));
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "process a frame (DONE seeded)");
	for (ok = 1, i = 0; i < W; i++)
		ok &= positions[i] == (uint16_t)(0x1000 + i);
	check(ok, "column positions copied from window 0's column area");
	for (ok = 1, i = 0; i < H; i++)
		ok &= positions[W + i] == (uint16_t)(0x2000 + i);
	check(ok, "row positions copied from window 0's row area");
	check(positions[W + H] == 0xeeee, "nothing written past the buffer");
	check(f.frame_count == 0x55 && f.positions_written == W + H && f.pos_frac_bits == 6,
	      "frame count, results and format reported");
	/* a window with columns only, over part of the frame: only its columns come back */
	good_config(&c);
	c.win_x0[0] = 3;
	c.win_x1[0] = 9;
	c.win_axis[0] = PLAZER_AXIS_COLS;
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure a columns window");
	good_frame(&f);
	memset(positions, 0xee, sizeof(positions));
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0 && f.positions_written == 6, "process a columns window");
	for (ok = 1, i = 0; i < 6; i++)
		ok &= positions[i] == (uint16_t)(0x1000 + 3 + i);
	check(ok && positions[6] == 0xeeee, "the window's columns, frame columns 3..8");
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure the whole frame again");
	/* results not wanted */
	good_frame(&f);
	f.positions = 0;
	f.positions_len = 0;
	check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0 && f.positions_written == W + H, "process with positions = 0");

	memset(&rs, 0, sizeof(rs));
	memset(positions, 0, sizeof(positions));
	rs.abi = PLAZER_IOC_ABI_VERSION;
	rs.positions = (uintptr_t)positions;
	rs.positions_len = W + H;
	check(ioctl(fd, PLAZER_IOC_RESULTS, &rs) == 0 && rs.width == W && rs.height == H &&
	      rs.positions_written == W + H && rs.win_x1[0] == W && rs.win_axis[0] == PLAZER_AXIS_BOTH &&
	      rs.win_axis[1] == 0, "results");
	for (ok = 1, i = 0; i < W; i++)
		ok &= positions[i] == (uint16_t)(0x1000 + i);
	check(ok, "results ioctl returns the columns");
	rs.positions_len = W + H - 1;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, ENOSPC, "results buffer too small");
	rs.positions_len = W + H;
	rs.positions = 0xc0000000u;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EFAULT, "results into kernel space");
	rs.positions = (uintptr_t)positions;
	rs.abi = 1;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EPROTO, "results of another ABI version");
	rs.abi = PLAZER_IOC_ABI_VERSION;
	{
		/* results to a read-only page: the frame runs, the copy-out faults */
		void *ro = mmap(NULL, 4096, PROT_READ, MAP_PRIVATE | MAP_ANONYMOUS, -1, 0);

		good_frame(&f);
		f.positions = (uintptr_t)ro;
		check_errno(fd, PLAZER_IOC_PROCESS, &f, EFAULT, "process with a read-only positions buffer");
		good_frame(&f);
		f.positions = 16;
		check_errno(fd, PLAZER_IOC_PROCESS, &f, EFAULT, "process with positions in page 0");
		munmap(ro, 4096);
		good_frame(&f);
		check(ioctl(fd, PLAZER_IOC_PROCESS, &f) == 0, "process works again after the fault");
	}
	rs.reserved[1] = 1;
	check_errno(fd, PLAZER_IOC_RESULTS, &rs, EINVAL, "results non-zero reserved");
	close(fd);
	read_frames();
	race();
	/* /init checks the registers the driver wrote once the module is gone and devmem may read them */
	out = fopen("/expect", "w");
	if (out) {
		fprintf(out, "THRESHOLD=0x%08X\nMIN_WEIGHT=0x%08X\nFRAME_WIDTH=0x%08X\nFRAME_HEIGHT=0x%08X\n"
			"COEF0=0x%08X\nCOEF3=0x%08X\nCOEF4=0x%08X\nPIXEL=0x%08X\n",
			77u, 123u, (unsigned int)W, (unsigned int)H, (unsigned int)c.coef[3],
			(unsigned int)c.coef[0], 0u,
			(unsigned int)(pixels[sizeof(pixels) - 4] | pixels[sizeof(pixels) - 3] << 8 |
				       pixels[sizeof(pixels) - 2] << 16 | (unsigned int)pixels[sizeof(pixels) - 1] << 24));
		fclose(out);
	}
	return failed;
}

/*
 * Two threads share one file: one keeps reconfiguring between a 16- and a 32-wide frame while the other
 * processes 16-wide frames into exactly 16 entries: every frame must either run at the size it checked
 * or be refused, never write past the buffer.  On this one-CPU VM the threads interleave only at
 * preemption points, so this is a check of the snapshot logic, not an exhaustive race test.
 */
static volatile int race_stop;
static int race_fd;

static void *race_configure(void *arg)
{
	struct plazer_ioc_config c;
	unsigned int i = 0, lcg = 1;

	(void)arg;
	good_config(&c);
	while (!race_stop) {
		/* a pseudo-random width each time: a deterministic emulator would see a fixed rhythm otherwise */
		lcg = lcg * 1103515245u + 12345u;
		c.width = ((lcg >> 16) & 1u) ? 32 : W;
		c.win_x1[0] = c.width;
		ioctl(race_fd, PLAZER_IOC_CONFIGURE, &c);
		i++;
		sched_yield();
	}
	return NULL;
}

static void race(void)
{
	static uint16_t guarded[W + H + 64];
	struct plazer_ioc_config mine;
	struct plazer_ioc_frame f;
	pthread_t th;
	int i, ok = 0, refused = 0, other = 0, j, intact = 1;

	race_fd = open_dev(0);
	race_stop = 0;
	check(pthread_create(&th, NULL, race_configure, NULL) == 0, "configure thread started");
	good_config(&mine);
	for (i = 0; i < 300; i++) {
		for (j = 0; j < W + H + 64; j++)
			guarded[j] = 0xabcd;
		/* set our width each time, so that most frames run and some race the other thread */
		ioctl(race_fd, PLAZER_IOC_CONFIGURE, &mine);
		good_frame(&f);
		f.positions = (uintptr_t)guarded;
		if (ioctl(race_fd, PLAZER_IOC_PROCESS, &f) == 0)
			ok++;
		else if (errno == EINVAL || errno == ENOSPC)
			refused++;
		else
			other++;
		for (j = W + H; j < W + H + 64; j++)
			intact &= guarded[j] == 0xabcd;
	}
	race_stop = 1;
	pthread_join(th, NULL);
	close(race_fd);
	printf("info race: %d frames ran, %d refused, %d other errors\n", ok, refused, other);
	check(intact, "no frame wrote past its buffer while another thread reconfigured the file");
	check(ok > 0 && other == 0, "racing frames either ran or were refused (EINVAL, ENOSPC)");
}

static int phase_unbind(void)
{
	static union record rec;
	struct plazer_ioc_status st;
	struct plazer_ioc_config c;
	struct read_job rj;
	pthread_t th;
	int fd = open_dev(0), ufd;
	ssize_t n;

	check(ioctl(fd, PLAZER_IOC_STATUS, &st) == 0, "status before unbind");
	/* a reader waiting for a frame that never comes (STATUS has no DONE) */
	rj.fd = fd;
	rj.rec = &rec;
	rj.n = 0;
	check(pthread_create(&th, NULL, read_blocking, &rj) == 0, "reader thread started");
	usleep(200000);
	ufd = open("/sys/bus/platform/drivers/plazer/unbind", O_WRONLY);
	n = ufd >= 0 ? write(ufd, "4f000000.plazer", 15) : -1;
	check(n == 15, "unbind the device with a file open");
	if (ufd >= 0)
		close(ufd);
	check(access("/dev/plazer", F_OK) != 0, "/dev/plazer is gone");
	pthread_join(th, NULL);
	check(rj.n == -1 && rj.err == ENODEV, "a reader blocked in read() is woken by the unbind: ENODEV");
	check(poll_in(fd, 0) & POLLHUP, "poll() on an unbound device reports POLLHUP");
	check_read_errno(fd, &rec, sizeof(rec), ENODEV, "read() on an unbound device");
	check_errno(fd, PLAZER_IOC_STATUS, &st, ENODEV, "status on an unbound device");
	good_config(&c);
	check(ioctl(fd, PLAZER_IOC_CONFIGURE, &c) == 0, "configure still validates (no register access)");
	check(close(fd) == 0, "close after unbind");
	return failed;
}

int main(int argc, char **argv)
{
	const char *phase = argc > 1 ? argv[1] : "";
	int r;

	if (!strcmp(phase, "timeout"))
		r = phase_timeout();
	else if (!strcmp(phase, "data"))
		r = phase_data();
	else if (!strcmp(phase, "unbind"))
		r = phase_unbind();
	else {
		fprintf(stderr, "usage: plazer_test timeout|data|unbind\n");
		return 2;
	}
	printf("plazer_test %s: %d passed, %d failed\n", phase, passed, failed);
	return r ? 1 : 0;
}
