// SPDX-License-Identifier: MIT
/*
 * Firmware in the loop, camera path: the driver core against the compiled Verilator camera SoC, linked
 * against its library (sim/harness/plazer_sim.h, PLAZER_SIM_CAMERA).  The sensor is played here: an
 * SCCB register file on the SoC's SCCB master wires, and the DVP pins of the frames in FRAMES.raw (each
 * H lines of 2 * W RGB565 bytes, as the sensor sends them).  libplazer reads the product ID and writes
 * registers through SCCB_CMD / SCCB_STATUS, starts the camera, and after every interrupt acknowledges
 * with plazer_camera_ack and reads the frame with plazer_read_frame; the last frame is committed in the
 * middle of that read, which must come back PLAZER_E_AGAIN.  Printed for tests/test_firmware_fil.py:
 * "C ..." the configuration, "F<k> <frame_count> <positions...>" each frame, "S ..." the camera status.
 * Usage: fil_camera FRAMES.raw
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "libplazer.h"
#include "plazer_regs.h"
#include "plazer_sim.h"

#define W 32u
#define H 24u
#define FRAME_BYTES ((size_t)H * 2u * W)
#define MAX_FRAMES 8u
/* the sensor's line and frame timing, in PCLKs and lines */
#define H_BLANK 10u
#define LINE (2u * W + H_BLANK)
#define VSYNC_LINES 1u
#define BACK_LINES 2u
#define FRONT_LINES 2u
#define FRAME_PCLKS ((size_t)(VSYNC_LINES + BACK_LINES + H + FRONT_LINES) * LINE)
/* the harness's nominal 150 MHz pipeline clock and a 24 MHz PCLK (the OV7670's at VGA) */
#define CLK_PS 6667u
#define PCLK_PS 41667u
#define CLOCKS_PER_US 150u
#define IRQ_WAIT_CLOCKS 2000000u
/* the OV7670 (plazer.sensors.OV7670): 7-bit address and product ID */
#define OV7670_ADDR 0x21u
#define OV7670_PID 0x0Au
#define OV7670_VER 0x0Bu

/* ---- the sensor's SCCB side: an 8-bit register file, fed the wire levels on every change ---- */
struct sensor {
	int silent; /* never answers: no power or XCLK */
	uint8_t regs[256];
	uint32_t writes;
	int scl, sda, drive;
	int active;   /* addressed by the transmission in progress */
	int bits;     /* SCL rising edges of the current byte (9 with the ACK bit) */
	int index;    /* bytes received in this transmission */
	int sending;  /* the current byte is the sensor's (a read) */
	int send_next;
	uint8_t in, out, pointer;
};

static void sensor_idle(struct sensor *s)
{
	s->active = 0;
	s->bits = 0;
	s->index = 0;
	s->sending = 0;
	s->send_next = 0;
	s->in = 0;
	s->drive = 0;
}

/* a received byte; whether the sensor acknowledges it */
static int sensor_accept(struct sensor *s, uint8_t byte)
{
	int index = s->index++;

	if (index == 0) {
		if (s->silent || (byte >> 1) != OV7670_ADDR) {
			s->active = 0;
			return 0;
		}
		/* a read sends the register the last write transmission pointed at, after this ACK */
		if (byte & 1u) {
			s->send_next = 1;
			s->out = s->regs[s->pointer];
		}
		return 1;
	}
	if (index == 1) {
		s->pointer = byte;
		return 1;
	}
	s->regs[s->pointer] = byte;
	s->writes++;
	return 1;
}

/* SCL fell: the next bit's SDA level may change now */
static void sensor_falling(struct sensor *s)
{
	if (s->sending) {
		if (s->bits >= 1 && s->bits <= 7)
			s->drive = !((s->out >> (7 - s->bits)) & 1u);
		else if (s->bits == 8)
			s->drive = 0; /* the master's NA bit */
		else if (s->bits == 9)
			sensor_idle(s);
		return;
	}
	if (s->bits == 8) {
		s->drive = sensor_accept(s, s->in);
	} else if (s->bits == 9) {
		s->bits = 0;
		s->in = 0;
		s->drive = 0;
		if (s->send_next) {
			s->sending = 1;
			s->send_next = 0;
			s->drive = !(s->out >> 7);
		}
	}
}

static int sensor_step(void *ctx, int scl, int sda)
{
	struct sensor *s = ctx;

	if (scl && s->scl && sda != s->sda) {
		/* SDA moving while SCL is high: START (or repeated START) falling, STOP rising */
		sensor_idle(s);
		s->active = !sda;
	} else if (scl && !s->scl && s->active) {
		s->bits++;
		if (s->bits <= 8 && !s->sending)
			s->in = (uint8_t)(s->in << 1 | (sda ? 1u : 0u));
	} else if (!scl && s->scl && s->active) {
		sensor_falling(s);
	}
	s->scl = scl;
	s->sda = sda;
	return s->drive;
}

/* ---- the driver core's environment ---- */
static plazer_sim *sim;
static int tear_armed; /* commit the queued frame inside the next plazer_read_frame */
static int failures;

static int sim_wait(void *ctx, uint32_t max_us, uint32_t *waited_us, uint32_t *events)
{
	uint64_t c0 = plazer_sim_cycles(ctx);

	plazer_sim_wait_irq(ctx, (uint64_t)(max_us ? max_us : 1u) * CLOCKS_PER_US);
	*waited_us = (uint32_t)((plazer_sim_cycles(ctx) - c0) / CLOCKS_PER_US);
	*events = 0;
	return 0;
}

/*
 * The first bus read after FRAME_COUNT's is the first position's: play the queued frame there and run
 * until it is committed, so the positions read around it are two frames' (what a reader preempted for a
 * whole frame period meets).
 */
static uint32_t tear_read32(void *ctx, uint32_t off)
{
	if (tear_armed == 2) {
		tear_armed = 0;
		plazer_sim_camera_play(ctx);
		if (!plazer_sim_wait_irq(ctx, IRQ_WAIT_CLOCKS))
			tear_armed = -1;
	} else if (tear_armed == 1 && off == PLAZER_FRAME_COUNT_ADDR) {
		tear_armed = 2;
	}
	return plazer_sim_read32(ctx, off);
}

static void expect(int got, int want, const char *what)
{
	printf("%s %s: %s (want %s)\n", got == want ? "ok" : "FAIL", what, plazer_strerror(got),
	       plazer_strerror(want));
	if (got != want)
		failures++;
}

static void expect_value(uint32_t got, uint32_t want, const char *what)
{
	printf("%s %s: 0x%02X (want 0x%02X)\n", got == want ? "ok" : "FAIL", what, (unsigned int)got,
	       (unsigned int)want);
	if (got != want)
		failures++;
}

/* ---- the sensor's pins ---- */
static uint8_t vsync[FRAME_PCLKS], href[FRAME_PCLKS], data[FRAME_PCLKS];

/*
 * One frame's PCLKs queued: VSYNC, back porch lines, each line's bytes with HREF, front porch lines
 * (bytes NULL: no lines, only the VSYNC and the blanking).
 */
static void show_frame(const uint8_t *bytes)
{
	uint32_t y, x, at = (VSYNC_LINES + BACK_LINES) * LINE;

	memset(vsync, 0, sizeof(vsync));
	memset(href, 0, sizeof(href));
	memset(data, 0, sizeof(data));
	memset(vsync, 1, (size_t)VSYNC_LINES * LINE);
	for (y = 0; bytes && y < H; y++, at += LINE) {
		for (x = 0; x < 2u * W; x++) {
			href[at + x] = 1;
			data[at + x] = bytes[y * 2u * W + x];
		}
	}
	plazer_sim_camera_show(sim, vsync, href, data, FRAME_PCLKS);
}

static void print_frame(uint32_t k, uint32_t frame_count, const uint16_t *pos, uint32_t n)
{
	uint32_t i;

	printf("F%u %u", (unsigned int)k, (unsigned int)frame_count);
	for (i = 0; i < n; i++)
		printf(" %u", (unsigned int)pos[i]);
	printf("\n");
}

/* The interrupt, as plazer.ko takes it: the hard handler silences the line, the thread acknowledges. */
static void take_irq(struct plazer_dev *dev, const char *what)
{
	struct plazer_camera_events ev;
	int fired = plazer_sim_wait_irq(sim, IRQ_WAIT_CLOCKS);
	uint32_t bits = fired ? plazer_irq_ack(&dev->io) : 0u;

	expect((fired && (bits & PLAZER_STATUS_DONE_MASK)) ? PLAZER_OK : PLAZER_E_TIMEOUT, PLAZER_OK, what);
	expect(plazer_camera_ack(dev, &ev), PLAZER_OK, "camera ack");
	expect((ev.done && !ev.errors) ? PLAZER_OK : PLAZER_E_HW, PLAZER_OK, "DONE acknowledged, no errors");
}

static void sensor_checks(struct plazer_dev *dev, struct sensor *s)
{
	static const uint8_t table[][2] = {{0x12, 0x14}, {0x40, 0xD0}, {0x8C, 0x00}, {0x3A, 0x04}};
	uint32_t i, v = 0;
	char what[64];

	expect(plazer_sccb_read(dev, OV7670_ADDR, 0, OV7670_PID, &v), PLAZER_OK, "SCCB read PID");
	expect_value(v, 0x76, "PID");
	expect(plazer_sccb_read(dev, OV7670_ADDR, 0, OV7670_VER, &v), PLAZER_OK, "SCCB read VER");
	expect_value(v, 0x73, "VER");
	for (i = 0; i < sizeof(table) / sizeof(table[0]); i++) {
		snprintf(what, sizeof(what), "SCCB write 0x%02X", table[i][0]);
		expect(plazer_sccb_write(dev, OV7670_ADDR, 0, table[i][0], table[i][1]), PLAZER_OK, what);
		expect_value(s->regs[table[i][0]], table[i][1], "landed in the sensor");
		v = 0xFFFF;
		expect(plazer_sccb_read(dev, OV7670_ADDR, 0, table[i][0], &v), PLAZER_OK, "SCCB read back");
		expect_value(v, table[i][1], "read back");
	}
	expect_value(s->writes, (uint32_t)(sizeof(table) / sizeof(table[0])), "writes the sensor saw");
	expect(plazer_sccb_read(dev, OV7670_ADDR + 1u, 0, OV7670_PID, &v), PLAZER_E_NACK,
	       "SCCB read of another address");
	s->silent = 1;
	expect(plazer_sccb_read(dev, OV7670_ADDR, 0, OV7670_PID, &v), PLAZER_E_NACK, "SCCB read, silent sensor");
	expect(plazer_sccb_write(dev, OV7670_ADDR, 0, 0x12, 0x80), PLAZER_E_NACK, "SCCB write, silent sensor");
	s->silent = 0;
	expect_value(s->writes, (uint32_t)(sizeof(table) / sizeof(table[0])), "nothing written while silent");
	expect(plazer_sccb_read(dev, OV7670_ADDR, 0, OV7670_PID, &v), PLAZER_OK, "SCCB read after the silence");
	expect_value(v, 0x76, "PID");
}

static uint8_t frames[MAX_FRAMES][FRAME_BYTES];

int main(int argc, char **argv)
{
	static struct sensor s;
	struct plazer_io io;
	struct plazer_dev dev;
	struct plazer_config cfg;
	struct plazer_camera cam = {PLAZER_CAMERA_CTRL_FORMAT_RGB565, 0, PLAZER_CAMERA_CTRL_LASER_ON, 0};
	struct plazer_camera_status cs;
	uint16_t pos[W + H];
	uint32_t n_frames, k, i, written = 0, fc = 0, fc0;
	size_t got;
	FILE *f;

	if (argc != 2)
		return 2;
	f = fopen(argv[1], "rb");
	if (!f)
		return 2;
	got = fread(frames, 1, sizeof(frames), f);
	fclose(f);
	n_frames = (uint32_t)(got / FRAME_BYTES);
	if (got % FRAME_BYTES || n_frames < 2) {
		fprintf(stderr, "fil_camera: %s: want whole frames of %u bytes, at least 2\n", argv[1],
			(unsigned int)FRAME_BYTES);
		return 2;
	}

	sim = plazer_sim_open_camera(NULL, CLK_PS, PCLK_PS);
	if (!sim) {
		fprintf(stderr, "fil_camera: plazer_sim_open_camera failed\n");
		return 3;
	}
	s.scl = s.sda = 1;
	s.regs[OV7670_PID] = 0x76;
	s.regs[OV7670_VER] = 0x73;
	plazer_sim_camera_sccb(sim, sensor_step, &s);
	io.read32 = plazer_sim_read32;
	io.write32 = plazer_sim_write32;
	io.wait = sim_wait;
	io.ctx = sim;
	memset(&dev, 0, sizeof(dev));
	expect(plazer_probe(&dev, &io), PLAZER_OK, "probe");
	expect(dev.info.camera ? PLAZER_OK : PLAZER_E_NOTSUP, PLAZER_OK, "a camera build");
	sensor_checks(&dev, &s);

	plazer_config_default(&cfg, W, H);
	cfg.threshold = 40;
	cfg.min_weight = 1;
	expect(plazer_configure(&dev, &cfg), PLAZER_OK, "configure");
	/* what the device runs: the kernel zero-padded to its taps */
	printf("C %u %u %u %u %u %u %u %u %u", (unsigned int)cfg.threshold, (unsigned int)cfg.min_weight,
	       (unsigned int)cfg.channel_weights[0], (unsigned int)cfg.channel_weights[1],
	       (unsigned int)cfg.channel_weights[2], (unsigned int)cfg.shift, (unsigned int)cfg.weight_mode,
	       (unsigned int)cfg.segment_mode, (unsigned int)dev.info.taps);
	for (i = 0; i < cfg.taps; i++)
		printf(" %u", (unsigned int)cfg.coef[i]);
	printf("\n");
	expect(plazer_set_irq(&dev, 1), PLAZER_OK, "interrupt on");
	expect(plazer_camera_start(&dev, &cam), PLAZER_OK, "camera start");
	fc0 = dev.io.read32(dev.io.ctx, PLAZER_FRAME_COUNT_ADDR);

	for (k = 0; k + 1 < n_frames; k++) {
		show_frame(frames[k]);
		plazer_sim_camera_play(sim);
		take_irq(&dev, "camera frame interrupt");
		expect(plazer_read_frame(&dev, pos, W + H, &written, &fc), PLAZER_OK, "read frame");
		expect_value(written, W + H, "positions");
		expect_value(fc - fc0, k + 1, "frame count");
		print_frame(k, fc, pos, written);
	}

	/* the last frame is committed while the one before is being read: a torn read, then it whole */
	show_frame(frames[k]);
	tear_armed = 1;
	dev.io.read32 = tear_read32;
	expect(plazer_read_frame(&dev, pos, W + H, &written, &fc), PLAZER_E_AGAIN, "read frame torn by a newer one");
	dev.io.read32 = plazer_sim_read32;
	expect(tear_armed ? PLAZER_E_TIMEOUT : PLAZER_OK, PLAZER_OK, "the newer frame committed during the read");
	expect_value(fc - fc0, k + 1, "frame count after the torn read");
	take_irq(&dev, "camera frame interrupt (torn)");
	expect(plazer_read_frame(&dev, pos, W + H, &written, &fc), PLAZER_OK, "read the newer frame");
	expect_value(fc - fc0, k + 1, "frame count");
	print_frame(k, fc, pos, written);

	/* a VSYNC and blanking after the last frame, so its size and period are measured */
	show_frame(NULL);
	plazer_sim_camera_play(sim);
	expect(plazer_camera_status(&dev, &cs), PLAZER_OK, "camera status");
	expect(plazer_camera_stop(&dev), PLAZER_OK, "camera stop");
	printf("S %u %u %u %u %u %u\n", (unsigned int)cs.width, (unsigned int)cs.height, (unsigned int)cs.frames,
	       (unsigned int)cs.dropped, (unsigned int)cs.errors, (unsigned int)cs.period);
	plazer_sim_close(sim);
	printf("fil_camera: %d failures\n", failures);
	return failures ? 1 : 0;
}
