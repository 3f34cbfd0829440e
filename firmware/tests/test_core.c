// SPDX-License-Identifier: MIT
/*
 * Unit tests of libplazer against the register-window model (regmodel.c).  Built natively with ASan and
 * UBSan and cross-built for armhf (run under qemu-arm-static) by firmware/Makefile; prints one line per
 * failed check and a final "N passed, N failed" line, exit status 1 on any failure.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "libplazer.h"
#include "plazer_regs.h"
#include "regmodel.h"

static int passed, failed;

#define CHECK(cond)                                                                  \
	do {                                                                         \
		if (cond) {                                                          \
			passed++;                                                    \
		} else {                                                             \
			failed++;                                                    \
			printf("FAIL %s:%d: %s\n", __func__, __LINE__, #cond);       \
		}                                                                    \
	} while (0)
#define CHECK_EQ(a, b)                                                                          \
	do {                                                                                    \
		long long a_ = (long long)(a), b_ = (long long)(b);                             \
		if (a_ == b_) {                                                                 \
			passed++;                                                               \
		} else {                                                                        \
			failed++;                                                               \
			printf("FAIL %s:%d: %s == %s (%lld != %lld)\n", __func__, __LINE__, #a, #b, \
			       a_, b_);                                                         \
		}                                                                               \
	} while (0)

/* a 16 x 8 frame in bytes, as a size_t so no int multiplication is ever widened */
static const size_t FRAME_16x8 = 384;

#define CAPS(w, h) rm_caps(w, h)
#define PIPE(taps, windows, frac) rm_pipe_caps(taps, windows, frac)

static struct regmodel M; /* big (a full frame of bytes): static, not on the stack */
static uint8_t frame[640 * 480 * 3];
static uint16_t cols[641], rows[481];

static uint32_t rng_state = 12345;
static uint32_t rnd(void)
{
	rng_state = rng_state * 1103515245u + 12345u;
	return rng_state >> 8;
}

static void fill_random(uint8_t *p, size_t n)
{
	size_t i;

	for (i = 0; i < n; i++)
		p[i] = (uint8_t)rnd();
}

/* a probed device over a fresh model */
static struct plazer_io setup(struct plazer_dev *dev)
{
	struct plazer_io io;

	rm_init(&M);
	io = rm_io(&M);
	CHECK_EQ(plazer_probe(dev, &io), PLAZER_OK);
	return io;
}

static void test_probe(void)
{
	struct plazer_dev dev;
	struct plazer_io io;

	io = setup(&dev);
	CHECK_EQ(dev.info.id, PLAZER_ID_MAGIC);
	CHECK_EQ(dev.info.version_major, PLAZER_SPEC_VERSION_MAJOR);
	CHECK_EQ(dev.info.max_width, 640);
	CHECK_EQ(dev.info.max_height, 480);
	CHECK_EQ(dev.info.taps, 15);
	CHECK_EQ(dev.info.windows, PLAZER_WINDOWS);
	CHECK_EQ(dev.info.pos_frac_bits, 6);
	CHECK_EQ(dev.info.addr_bytes, PLAZER_ADDR_BYTES);
	CHECK_EQ(dev.info.fifo_depth, PLAZER_FIFO_DEPTH);
	CHECK_EQ(M.unmapped_accesses, 0);

	CHECK_EQ(plazer_probe(NULL, &io), PLAZER_E_INVAL);
	CHECK_EQ(plazer_probe(&dev, NULL), PLAZER_E_INVAL);
	io.read32 = NULL;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_INVAL);
	io = rm_io(&M);

	M.id = PLAZER_UNMAPPED_VALUE; /* what a bus without the SoC behind it answers */
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_NODEV);
	CHECK_EQ(plazer_configure(&dev, &dev.cfg), PLAZER_E_STATE); /* a failed probe leaves it unusable */
	M.id = PLAZER_ID_MAGIC;
	M.version = plazer_version_major_replace(0u, PLAZER_SPEC_VERSION_MAJOR + 1u);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_VERSION);
	M.version = plazer_version_minor_replace(PLAZER_VERSION_RESET, 7u); /* a newer minor is compatible */
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(dev.info.version_minor, 7);
	M.caps = CAPS(PLAZER_MAX_FRAME + 1u, PLAZER_MAX_HEIGHT);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	M.caps = CAPS(0u, PLAZER_MAX_HEIGHT);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	M.caps = CAPS(PLAZER_MAX_WIDTH, PLAZER_MAX_HEIGHT);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS - 1u, PLAZER_WINDOWS, 6u);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS, 0u, 6u); /* no window */
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS, PLAZER_MAX_WINDOWS + 1u, 6u);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS, PLAZER_WINDOWS, 5u); /* Q11.5 is not the format of 640x480 */
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);
	/* any build of the spec is understood: its format and address space follow from CAPS */
	M.caps = CAPS(1920u, 1080u);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS, 2u, 5u);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(dev.info.pos_frac_bits, 5);
	CHECK_EQ(dev.info.addr_bytes, 0x8000u);
	M.caps = CAPS(4096u, 2160u);
	M.pipe_caps = PIPE(7u, 4u, 4u);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(dev.info.windows, 4);
	CHECK_EQ(dev.info.addr_bytes, 0x20000u);
	CHECK_EQ(plazer_results_offset(4096u, 2160u, 4u, 3u, 1), 0x10000u + 7u * 0x2000u);
	M.caps = CAPS(PLAZER_MAX_WIDTH, PLAZER_MAX_HEIGHT);
	M.pipe_caps = PIPE(PLAZER_MAX_TAPS, PLAZER_WINDOWS, 6u);
	M.fifo_depth = 0;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_E_RANGE);

	/* probe leaves an armed device idle and clears stale events */
	rm_init(&M);
	M.width = 4;
	M.height = 4;
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_START_MASK);
	M.errors = PLAZER_ERRORS_W1C_MASK;
	CHECK(M.busy);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK(!M.busy);
	CHECK_EQ(M.errors, 0);
}

static void test_config_check(void)
{
	struct plazer_dev dev;
	struct plazer_config c, bad;

	setup(&dev);
	CHECK_EQ(plazer_config_default(&c, 640, 480), PLAZER_OK);
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_OK);
	CHECK_EQ(plazer_config_default(NULL, 1, 1), PLAZER_E_INVAL);
	CHECK_EQ(plazer_config_check(NULL, &c), PLAZER_E_INVAL);
	CHECK_EQ(plazer_config_check(&dev.info, NULL), PLAZER_E_INVAL);

#define BAD(field, value, err)                                         \
	do {                                                           \
		bad = c;                                               \
		bad.field = (value);                                   \
		CHECK_EQ(plazer_config_check(&dev.info, &bad), (err)); \
	} while (0)
	BAD(width, 0, PLAZER_E_INVAL);
	BAD(height, 0, PLAZER_E_INVAL);
	BAD(width, 641, PLAZER_E_RANGE);
	BAD(height, 481, PLAZER_E_RANGE);
	BAD(threshold, PLAZER_THRESHOLD_VALUE_LIMIT + 1u, PLAZER_E_INVAL);
	BAD(min_weight, PLAZER_MIN_WEIGHT_VALUE_LIMIT + 1u, PLAZER_E_INVAL);
	BAD(shift, PLAZER_COEF_SHIFT_VALUE_LIMIT + 1u, PLAZER_E_INVAL);
	BAD(weight_mode, PLAZER_CTRL_WEIGHT_MODE_LIMIT + 1u, PLAZER_E_INVAL);
	BAD(segment_mode, 2, PLAZER_E_INVAL);
	BAD(channel_weights[1], 257, PLAZER_E_INVAL);
	BAD(taps, 8, PLAZER_E_INVAL);
	BAD(taps, 1, PLAZER_E_INVAL);
	BAD(taps, 17, PLAZER_E_INVAL);
	BAD(coef[0], 4096, PLAZER_E_INVAL);
	BAD(coef[1], 115, PLAZER_E_INVAL); /* asymmetric */
	bad = c;
	bad.coef[0] = bad.coef[6] = 4096;
	CHECK_EQ(plazer_config_check(&dev.info, &bad), PLAZER_E_INVAL);
#undef BAD
	/* a 15-tap kernel does not fit a 7-tap device */
	dev.info.taps = 7;
	bad = c;
	bad.taps = 15;
	memset(bad.coef, 0, sizeof(bad.coef));
	bad.coef[7] = 1024;
	CHECK_EQ(plazer_config_check(&dev.info, &bad), PLAZER_E_RANGE);
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_OK);
}

static void test_configure_registers(void)
{
	struct plazer_dev dev;
	struct plazer_config c;
	uint32_t d;

	setup(&dev);
	plazer_config_default(&c, 33, 17);
	c.threshold = 99;
	c.min_weight = 0x3ffff;
	c.channel_weights[0] = 77;
	c.channel_weights[1] = 150;
	c.channel_weights[2] = 256;
	c.shift = 11;
	c.weight_mode = 1;
	c.segment_mode = 0;
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(M.width, 33);
	CHECK_EQ(M.height, 17);
	CHECK_EQ(M.threshold, 99);
	CHECK_EQ(M.min_weight, 0x3ffff);
	CHECK_EQ(M.channel_weights, 77u << PLAZER_CHANNEL_WEIGHTS_R_OFFSET | 150u << PLAZER_CHANNEL_WEIGHTS_G_OFFSET |
				    256u << PLAZER_CHANNEL_WEIGHTS_B_OFFSET);
	CHECK_EQ(M.coef_shift, 11);
	CHECK_EQ(M.ctrl & PLAZER_CTRL_WEIGHT_MODE_MASK, PLAZER_CTRL_WEIGHT_MODE_MASK);
	CHECK_EQ(M.ctrl & PLAZER_CTRL_SEGMENT_MODE_MASK, 0);
	/* COEFd = distance d from the centre; the 7-tap kernel zero padded on a 15-tap device */
	for (d = 0; d < PLAZER_N_COEF; d++)
		CHECK_EQ(M.coef[d], d <= 3 ? c.coef[3 + d] : 0);
	/* window 0 over the whole frame with both axes, every other window off */
	CHECK_EQ(M.win_x[0], plazer_win0_x_x1_replace(0u, 33u));
	CHECK_EQ(M.win_y[0], plazer_win0_y_y1_replace(0u, 17u));
	CHECK_EQ(M.win_axis[0], PLAZER_AXIS_BOTH);
	for (d = 1; d < PLAZER_WINDOWS; d++)
		CHECK_EQ(M.win_axis[d] | M.win_x[d] | M.win_y[d], 0);
	CHECK_EQ(M.errors, 0);
	CHECK_EQ(plazer_configure(&dev, NULL), PLAZER_E_INVAL);
	CHECK_EQ(plazer_configure(NULL, &c), PLAZER_E_INVAL);
	c.width = 0;
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_E_INVAL);
	CHECK_EQ(M.width, 33); /* a rejected configuration writes nothing */

	/* someone else armed the device: configure refuses instead of corrupting that frame */
	c.width = 8;
	c.windows[0].x1 = 8;
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_START_MASK);
	CHECK(M.busy);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_E_BUSY);
	CHECK_EQ(M.errors & PLAZER_ERRORS_BUSY_WRITE_MASK, 0);
}

/* The model refuses what the SoC refuses: a value that does not fit its field is never cut. */
static void test_values_that_do_not_fit(void)
{
	rm_init(&M);
	rm_write32(&M, PLAZER_THRESHOLD_ADDR, 80);
	rm_write32(&M, PLAZER_THRESHOLD_ADDR, 300);
	CHECK_EQ(M.threshold, 80);
	CHECK_EQ(M.errors, PLAZER_ERRORS_BAD_VALUE_MASK);
	CHECK(!plazer_threshold_accepts(300) && plazer_threshold_accepts(PLAZER_THRESHOLD_VALUE_LIMIT));
	rm_write32(&M, PLAZER_ERRORS_ADDR, PLAZER_ERRORS_W1C_MASK);
	/* a stray bit refuses the whole CTRL write: no START */
	M.width = 4;
	M.height = 4;
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_START_MASK | ~PLAZER_CTRL_FIELDS_MASK);
	CHECK(!M.busy);
	CHECK_EQ(M.errors, PLAZER_ERRORS_BAD_VALUE_MASK);
	rm_write32(&M, PLAZER_ERRORS_ADDR, PLAZER_ERRORS_W1C_MASK);
	/* an oversized frame is stored as written and START refuses it against CAPS */
	rm_write32(&M, PLAZER_FRAME_WIDTH_ADDR, 4736);
	CHECK_EQ(M.width, 4736);
	CHECK_EQ(M.errors, 0);
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_START_MASK);
	CHECK(!M.busy);
	CHECK_EQ(M.errors, PLAZER_ERRORS_BAD_CONFIG_MASK);
}

/* Run a frame in chunks of `chunk` pixels (0 = one call) and check bytes in, results out. */
static void run_frame(uint32_t w, uint32_t h, uint32_t chunk, uint32_t fifo, int irq)
{
	struct plazer_dev dev;
	struct plazer_config c;
	struct plazer_io io;
	uint32_t n = w * h, sent = 0, step, i;
	int err = 0;

	io = setup(&dev);
	M.fifo_depth = fifo;
	M.io = &io;
	M.isr = irq;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(plazer_set_irq(&dev, irq), PLAZER_OK);
	plazer_config_default(&c, w, h);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	fill_random(frame, (size_t)n * 3);
	if (chunk == 0) {
		err = plazer_process_frame(&dev, frame, (size_t)n * 3, 1000000);
	} else {
		CHECK_EQ(plazer_frame_begin(&dev), PLAZER_OK);
		while (!err && sent < n) {
			step = n - sent < chunk ? n - sent : chunk;
			err = plazer_push_pixels(&dev, frame + (size_t)3 * sent, step);
			sent += step;
		}
		if (!err)
			err = plazer_frame_end(&dev, 1000000);
	}
	CHECK_EQ(err, PLAZER_OK);
	CHECK_EQ(M.overflow_writes, 0);
	CHECK_EQ(M.errors, 0);
	CHECK_EQ(M.received_words, plazer_pixel_words(w, h));
	CHECK(memcmp(M.bytes, frame, (size_t)n * 3) == 0);
	for (i = n * 3; i < 4 * M.received_words; i++)
		CHECK_EQ(M.bytes[i], 0); /* the last word is zero padded */
	CHECK_EQ(M.frame_count, 1);
	CHECK_EQ(M.status_done, 0); /* frame_end acknowledged DONE */
	CHECK_EQ(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK, 0);
	if (irq)
		CHECK(M.irq_acks >= 1);
	memset(cols, 0xAA, sizeof(cols));
	memset(rows, 0xAA, sizeof(rows));
	CHECK_EQ(plazer_read_results(&dev, cols, w, rows, h), PLAZER_OK);
	for (i = 0; i < w; i++)
		if (cols[i] != rm_expected_col(&M, 0, i))
			break;
	CHECK_EQ(i, w);
	for (i = 0; i < h; i++)
		if (rows[i] != rm_expected_row(&M, 0, i))
			break;
	CHECK_EQ(i, h);
	CHECK_EQ(cols[w], 0xAAAA); /* nothing written past the requested entries */
	CHECK_EQ(rows[h], 0xAAAA);
	CHECK_EQ(M.unmapped_accesses, 0);
}

static void test_frames(void)
{
	run_frame(1, 1, 0, 512, 0);
	run_frame(3, 1, 0, 512, 0);
	run_frame(5, 3, 1, 2, 0);      /* one pixel per call through a 2-word FIFO */
	run_frame(7, 5, 3, 1, 1);      /* 1-word FIFO, interrupt-driven wait */
	run_frame(33, 17, 11, 16, 1);
	run_frame(640, 480, 1365, 512, 1); /* the kernel module's chunk size */
	run_frame(640, 480, 0, 512, 0);
	run_frame(639, 479, 1000, 7, 0);
}

/* Two windows programmed, read back through WINn_* and their results areas */
static void test_windows(void)
{
	struct plazer_dev dev;
	struct plazer_config c;
	uint16_t pos[64];
	uint32_t i, nc, nr, written;
	const uint32_t w = 12, h = 6;

	setup(&dev);
	plazer_config_default(&c, w, h);
	CHECK_EQ(c.n_windows, 1);
	CHECK_EQ(c.windows[0].x1, w);
	CHECK_EQ(c.windows[0].axis, PLAZER_AXIS_BOTH);
	c.n_windows = 2;
	c.windows[0] = (struct plazer_window){ 3, 1, 9, 5, PLAZER_AXIS_COLS };
	c.windows[1] = (struct plazer_window){ 0, 2, 12, 6, PLAZER_AXIS_ROWS };
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(M.win_x[0], plazer_win0_x_x1_replace(plazer_win0_x_x0_replace(0u, 3u), 9u));
	CHECK_EQ(M.win_y[0], plazer_win0_y_y1_replace(plazer_win0_y_y0_replace(0u, 1u), 5u));
	CHECK_EQ(M.win_axis[0], PLAZER_AXIS_COLS);
	CHECK_EQ(rm_read32(&M, PLAZER_WIN_X_ADDR(1)), plazer_win0_x_x1_replace(0u, 12u));
	CHECK_EQ(rm_read32(&M, PLAZER_WIN_AXIS_ADDR(1)), PLAZER_AXIS_ROWS);
	CHECK_EQ(M.errors, 0); /* the core writes only the windows the device has */
	fill_random(frame, (size_t)w * h * 3);
	CHECK_EQ(plazer_process_frame(&dev, frame, (size_t)w * h * 3, 100000), PLAZER_OK);
	CHECK_EQ(plazer_window_counts(&c, 0, &nc, &nr), PLAZER_OK);
	CHECK_EQ(nc, 6);
	CHECK_EQ(nr, 0);
	CHECK_EQ(plazer_window_counts(&c, 1, &nc, &nr), PLAZER_OK);
	CHECK_EQ(nc, 0);
	CHECK_EQ(nr, 4);
	memset(cols, 0xAA, sizeof(cols));
	CHECK_EQ(plazer_read_window(&dev, 0, cols, 6, NULL, 0), PLAZER_OK);
	for (i = 0; i < 6; i++)
		CHECK_EQ(cols[i], rm_expected_col(&M, 0, 3 + i)); /* frame columns 3..8, odd first */
	CHECK_EQ(cols[6], 0xAAAA);
	CHECK_EQ(plazer_read_window(&dev, 0, cols, 7, NULL, 0), PLAZER_E_INVAL); /* more than it has */
	CHECK_EQ(plazer_read_window(&dev, 0, NULL, 0, rows, 1), PLAZER_E_INVAL); /* it has no rows */
	CHECK_EQ(plazer_read_window(&dev, 1, NULL, 0, rows, 4), PLAZER_OK);
	for (i = 0; i < 4; i++)
		CHECK_EQ(rows[i], rm_expected_row(&M, 1, 2 + i));
	CHECK_EQ(plazer_read_window(&dev, PLAZER_WINDOWS, NULL, 0, NULL, 0), PLAZER_E_INVAL);
	CHECK_EQ(plazer_read_positions(&dev, pos, 9, &written), PLAZER_E_RANGE);
	CHECK_EQ(written, 0);
	CHECK_EQ(plazer_read_positions(&dev, pos, 64, &written), PLAZER_OK);
	CHECK_EQ(written, 10);
	for (i = 0; i < 6; i++)
		CHECK_EQ(pos[i], rm_expected_col(&M, 0, 3 + i));
	for (i = 0; i < 4; i++)
		CHECK_EQ(pos[6 + i], rm_expected_row(&M, 1, 2 + i));

	/* windows the spec or the device does not take, refused before any register is written */
	c.windows[1].x1 = w + 1; /* outside the frame */
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_E_INVAL);
	c.windows[1].x1 = w;
	c.windows[1].axis = 4;
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_E_INVAL);
	c.windows[0].axis = PLAZER_AXIS_OFF;
	c.windows[1].axis = PLAZER_AXIS_OFF; /* none on */
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_E_INVAL);
	c.windows[1].axis = PLAZER_AXIS_ROWS;
	c.windows[0].x0 = 9; /* an empty window is fine while it is off */
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_OK);
	c.n_windows = 0;
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_E_INVAL);
	c.n_windows = PLAZER_WINDOWS + 1u; /* more than this device has */
	c.windows[PLAZER_WINDOWS] = (struct plazer_window){ 0, 0, 1, 1, PLAZER_AXIS_COLS };
	CHECK_EQ(plazer_config_check(&dev.info, &c), PLAZER_E_RANGE);
	/* the device refuses writes to a window it lacks, and reads it as 0 */
	rm_write32(&M, PLAZER_WIN_X_ADDR(PLAZER_WINDOWS), 1u);
	CHECK(M.errors & PLAZER_ERRORS_BAD_VALUE_MASK);
	CHECK_EQ(rm_read32(&M, PLAZER_WIN_X_ADDR(PLAZER_WINDOWS)), 0);
	CHECK_EQ(M.unmapped_accesses, 0);

	/* a window outside the frame that reaches the device is a framing error, not results */
	M.errors = 0;
	plazer_config_default(&c, w, h);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	rm_write32(&M, PLAZER_WIN_X_ADDR(0), plazer_win0_x_x1_replace(0u, w + 1u));
	CHECK_EQ(plazer_process_frame(&dev, frame, (size_t)w * h * 3, 100000), PLAZER_E_HW);
	CHECK(M.pipe_errors & PLAZER_PIPE_ERRORS_BAD_CONFIG_MASK);
}

static void test_order_and_bounds(void)
{
	struct plazer_dev dev;
	struct plazer_config c;
	uint8_t px[12] = { 0 };

	setup(&dev);
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_E_STATE);               /* not configured */
	CHECK_EQ(plazer_push_pixels(&dev, px, 1), PLAZER_E_STATE);        /* no frame */
	CHECK_EQ(plazer_frame_end(&dev, 10), PLAZER_E_STATE);
	CHECK_EQ(plazer_read_results(&dev, cols, 1, NULL, 0), PLAZER_E_STATE);
	plazer_config_default(&c, 2, 2);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, px, 11, 1000), PLAZER_E_INVAL); /* wrong length */
	CHECK_EQ(plazer_process_frame(&dev, NULL, 12, 1000), PLAZER_E_INVAL);
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_OK);
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_E_STATE);                /* already in a frame */
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_E_BUSY);
	CHECK_EQ(plazer_push_pixels(&dev, NULL, 1), PLAZER_E_INVAL);
	CHECK_EQ(plazer_push_pixels(&dev, px, 5), PLAZER_E_INVAL);          /* more than the frame */
	CHECK_EQ(plazer_push_pixels(&dev, px, 3), PLAZER_OK);
	CHECK_EQ(plazer_push_pixels(&dev, px, 2), PLAZER_E_INVAL);
	CHECK_EQ(plazer_frame_end(&dev, 1000), PLAZER_E_STATE);             /* one pixel short */
	CHECK_EQ(plazer_read_results(&dev, cols, 2, rows, 2), PLAZER_E_BUSY);
	CHECK_EQ(plazer_abort(&dev), PLAZER_OK);
	CHECK(!M.busy);
	CHECK_EQ(plazer_read_results(&dev, cols, 3, rows, 2), PLAZER_E_INVAL); /* more than the frame has */
	CHECK_EQ(plazer_read_results(&dev, NULL, 2, rows, 2), PLAZER_E_INVAL);
	CHECK_EQ(plazer_read_results(&dev, cols, 0, NULL, 0), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, px, 12, 100000), PLAZER_OK);    /* and it works after abort */
	CHECK_EQ(M.errors, 0);
	CHECK_EQ(plazer_read_status(&dev, NULL), PLAZER_E_INVAL);
	CHECK_EQ(plazer_read_errors(&dev, NULL), PLAZER_E_INVAL);
	CHECK_EQ(plazer_clear_errors(&dev, (PLAZER_ERRORS_W1C_MASK + 1u) & ~PLAZER_ERRORS_W1C_MASK), PLAZER_E_INVAL);
	CHECK_EQ(plazer_abort(NULL), PLAZER_E_INVAL);
	CHECK_EQ(plazer_soft_reset(NULL), PLAZER_E_INVAL);
	CHECK_EQ(plazer_set_irq(NULL, 1), PLAZER_E_INVAL);
	CHECK_EQ(M.unmapped_accesses, 0);
}

static void test_timeouts_and_errors(void)
{
	struct plazer_dev dev;
	struct plazer_config c;
	struct plazer_status st;
	struct plazer_io io;
	uint32_t errs;

	/* the pipeline never finishes: a timeout, then abort, then the next frame works */
	io = setup(&dev);
	plazer_config_default(&c, 16, 8);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	fill_random(frame, FRAME_16x8);
	M.never_done = 1;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 5000), PLAZER_E_TIMEOUT);
	CHECK(!M.busy); /* process_frame aborted it */
	CHECK(!dev.in_frame);
	M.never_done = 0;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_OK);

	/* frame_end alone leaves the frame armed so the caller may wait longer */
	M.done_delay_ticks = 50;
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_OK);
	CHECK_EQ(plazer_push_pixels(&dev, frame, 16 * 8), PLAZER_OK);
	CHECK_EQ(plazer_frame_end(&dev, 100), PLAZER_E_TIMEOUT);
	CHECK(dev.in_frame);
	CHECK_EQ(plazer_frame_end(&dev, 100000), PLAZER_OK);
	M.done_delay_ticks = 2;

	/* a stuck FIFO: the push times out instead of overflowing it */
	M.drain_per_tick = 0;
	M.fifo_depth = 4;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_E_TIMEOUT);
	CHECK_EQ(M.overflow_writes, 0);
	CHECK(!M.busy);
	M.drain_per_tick = 64;

	/* the pipeline flags a framing error mid-frame: PLAZER_E_HW, the flags readable and clearable */
	M.inject_error_at = 10;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_E_HW);
	CHECK_EQ(plazer_read_errors(&dev, &errs), PLAZER_OK);
	CHECK(errs & PLAZER_ERRORS_FRAMING_MASK);
	CHECK_EQ(plazer_read_status(&dev, &st), PLAZER_OK);
	CHECK(st.status & PLAZER_STATUS_ERROR_MASK);
	/* pixels after the error are dropped by the device (PIXEL_IDLE) until the core notices */
	CHECK_EQ(plazer_clear_errors(&dev, PLAZER_ERRORS_FRAMING_MASK | PLAZER_ERRORS_PIXEL_IDLE_MASK),
		 PLAZER_OK);
	CHECK_EQ(plazer_read_errors(&dev, &errs), PLAZER_OK);
	CHECK_EQ(errs, 0);
	M.inject_error_at = 0;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_OK);

	/* the same error with the interrupt: the handler's events end the wait */
	M.isr = 1;
	M.io = &io;
	CHECK_EQ(plazer_set_irq(&dev, 1), PLAZER_OK);
	M.inject_error_at = 10;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_E_HW);
	CHECK(M.last_events & PLAZER_STATUS_ERROR_MASK);
	M.inject_error_at = 0;

	/* an interrupted wait is reported as such and the frame can be aborted */
	M.wait_ret = PLAZER_E_INTR;
	M.never_done = 1;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_E_INTR);
	CHECK(!dev.in_frame);
	M.wait_ret = -42;
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_E_IO);
	M.wait_ret = 0;
	M.never_done = 0;

	/* START refused by the device (another master armed it): reported, nothing pushed */
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_START_MASK);
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_E_BUSY);
	rm_write32(&M, PLAZER_CTRL_ADDR, PLAZER_CTRL_ABORT_MASK);

	/* no wait hook at all: the core busy-polls and still times out */
	io.wait = NULL;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 1000), PLAZER_E_TIMEOUT);
	CHECK_EQ(M.unmapped_accesses, 0);
}

static void test_soft_reset_and_status(void)
{
	struct plazer_dev dev;
	struct plazer_config c;
	struct plazer_status st;

	setup(&dev);
	plazer_config_default(&c, 10, 10);
	c.threshold = 5;
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	fill_random(frame, 300);
	CHECK_EQ(plazer_process_frame(&dev, frame, 300, 100000), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, frame, 300, 100000), PLAZER_OK);
	CHECK_EQ(plazer_read_status(&dev, &st), PLAZER_OK);
	CHECK_EQ(st.frame_count, 2);
	CHECK(st.cycles > 0);
	CHECK_EQ(st.errors, 0);
	CHECK_EQ(st.fifo_level, 0);
	CHECK_EQ(plazer_soft_reset(&dev), PLAZER_OK);
	CHECK_EQ(M.threshold, PLAZER_THRESHOLD_RESET);
	CHECK_EQ(M.width, 0);
	CHECK_EQ(M.frame_count, 0);
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_E_STATE); /* must configure again */
	CHECK_EQ(plazer_configure(&dev, &c), PLAZER_OK);
	CHECK_EQ(plazer_process_frame(&dev, frame, 300, 100000), PLAZER_OK);
	M.id = 0; /* a reset that takes the device off the bus */
	CHECK_EQ(plazer_soft_reset(&dev), PLAZER_E_HW);
}

static void test_sigma(void)
{
	uint32_t k[15], d[15];
	struct plazer_config c;
	unsigned int i;

	CHECK_EQ(plazer_kernel_from_sigma(1.5, 7, 10, k), PLAZER_OK);
	plazer_config_default(&c, 1, 1);
	for (i = 0; i < 7; i++)
		CHECK_EQ(k[i], c.coef[i]); /* the fixed default equals the computed one */
	for (i = 7; i < 15; i++)
		CHECK_EQ(k[i], 0);
	CHECK_EQ(plazer_kernel_from_sigma(0.0, 7, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(-1.0, 7, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(INFINITY, 7, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(NAN, 7, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(1.0, 8, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(1.0, 17, 10, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(1.0, 7, 5, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(1.0, 7, 12, k), PLAZER_E_INVAL);
	CHECK_EQ(plazer_kernel_from_sigma(1.0, 7, 10, NULL), PLAZER_E_INVAL);
	/* sums to 1 << shift, symmetric, falls away from the centre, for a sweep */
	for (i = 1; i < 200; i++) {
		uint32_t taps = 3 + 2 * (i % 7), shift = 6 + i % 6, s = 0, j, ok = 1;

		CHECK_EQ(plazer_kernel_from_sigma(0.05 * i, taps, shift, d), PLAZER_OK);
		for (j = 0; j < taps; j++) {
			s += d[j];
			ok &= d[j] == d[taps - 1 - j];
			if (j > 0 && j <= taps / 2)
				ok &= d[j] >= d[j - 1];
		}
		CHECK_EQ(s, 1u << shift);
		CHECK(ok);
	}
}

/* A build without a camera input refuses every camera call; its CAMERA_* registers stay untouched */
static void test_camera_absent(void)
{
	struct plazer_dev dev;
	struct plazer_config cfg;
	struct plazer_camera cam = { PLAZER_CAMERA_CTRL_FORMAT_RGB565, 0, PLAZER_CAMERA_CTRL_LASER_ON, 0 };
	struct plazer_camera_status cs;
	struct plazer_camera_events ev;
	uint32_t v = 0, writes;

	setup(&dev);
	CHECK_EQ(dev.info.camera, 0);
	CHECK_EQ(dev.info.packets, 0);
	CHECK_EQ(plazer_config_default(&cfg, 16, 8), PLAZER_OK);
	CHECK_EQ(plazer_configure(&dev, &cfg), PLAZER_OK);
	writes = (uint32_t)M.writes;
	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x12, 0x80), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_sccb_read(&dev, 0x21, 0, 0x0a, &v), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_camera_start(&dev, &cam), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_camera_check(&dev.info, &cam), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_camera_stop(&dev), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_camera_status(&dev, &cs), PLAZER_E_NOTSUP);
	CHECK_EQ(plazer_camera_ack(&dev, &ev), PLAZER_E_NOTSUP);
	CHECK_EQ(M.writes, writes);
	CHECK_EQ(M.errors, 0);
	/* the registers exist and read 0 */
	CHECK_EQ(rm_read32(&M, PLAZER_CAMERA_CTRL_ADDR), 0);
	CHECK_EQ(M.unmapped_accesses, 0);
}

/* SCCB_DEVICE / SCCB_CMD as the core writes them, the poll, a NACK and a stuck master */
static void test_sccb(void)
{
	struct plazer_dev dev;
	struct plazer_io io;
	uint32_t v = 0;
	uint64_t waits;

	rm_init_camera(&M);
	io = rm_io(&M);
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(dev.info.camera, 1);
	CHECK_EQ(dev.info.packets, 1);
	CHECK_EQ(dev.info.background, 0);
	CHECK_EQ(dev.info.pipe_caps, M.pipe_caps);

	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x12, 0x80), PLAZER_OK);
	CHECK_EQ(M.sccb_device, 0x21);
	/* REG 0x12, DATA 0x80, OP WRITE; GO is a pulse and reads back 0 */
	CHECK_EQ(M.sccb_cmd, 0x00800012u);
	CHECK_EQ(M.sensor[0x12], 0x80);
	CHECK_EQ(M.sccb_gos, 1);
	M.sensor[0x0a] = 0x76;
	CHECK_EQ(plazer_sccb_read(&dev, 0x21, 0, 0x0a, &v), PLAZER_OK);
	CHECK_EQ(v, 0x76);
	CHECK_EQ(M.sccb_cmd, 0x0100000au); /* OP READ */
	/* an OV5640: 16-bit register addresses */
	M.sensor[0x0a] = 0x56;
	CHECK_EQ(plazer_sccb_read(&dev, 0x3c, 1, 0x300a, &v), PLAZER_OK);
	CHECK_EQ(v, 0x56);
	CHECK_EQ(M.sccb_device, 0x13cu);
	CHECK_EQ(M.sccb_cmd, 0x0100300au);
	CHECK_EQ(M.errors, 0);

	/* values the registers cannot carry: refused before any write */
	CHECK_EQ(plazer_sccb_write(&dev, 0x80, 0, 0x12, 0), PLAZER_E_INVAL);
	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x100, 0), PLAZER_E_INVAL);
	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x12, 0x100), PLAZER_E_INVAL);
	CHECK_EQ(plazer_sccb_write(&dev, 0x3c, 1, 0x10000, 0), PLAZER_E_INVAL);
	CHECK_EQ(plazer_sccb_read(&dev, 0x21, 0, 0x0a, NULL), PLAZER_E_INVAL);
	CHECK_EQ(M.sccb_gos, 3);

	M.sccb_nack = 1;
	CHECK_EQ(plazer_sccb_read(&dev, 0x21, 0, 0x0a, &v), PLAZER_E_NACK);
	M.sccb_nack = 0;
	/* a master that never finishes: a bounded poll, then the timeout */
	M.sccb_ticks = 0;
	waits = M.waits;
	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x12, 0x80), PLAZER_E_TIMEOUT);
	CHECK(M.waits - waits >= PLAZER_SCCB_TIMEOUT_US / 10u && M.waits - waits <= PLAZER_SCCB_TIMEOUT_US + 1u);
	/* the next access waits for it, and gives up the same way without another GO */
	CHECK_EQ(plazer_sccb_write(&dev, 0x21, 0, 0x12, 0x80), PLAZER_E_TIMEOUT);
	CHECK_EQ(M.sccb_gos, 5);
	CHECK(strcmp(plazer_strerror(PLAZER_E_NACK), "unknown error") != 0);
}

/* Camera start/stop, the interrupt of each frame, a frame torn by a newer one, status and errors */
static void test_camera_frames(void)
{
	struct plazer_dev dev;
	struct plazer_io io;
	struct plazer_config cfg;
	struct plazer_camera cam = { PLAZER_CAMERA_CTRL_FORMAT_YUV422, 1, PLAZER_CAMERA_CTRL_LASER_OFF, 0 };
	struct plazer_camera bad;
	struct plazer_camera_status cs;
	struct plazer_camera_events ev;
	uint16_t pos[16 + 8 + 1];
	uint32_t written = 0, fc = 0, i, ctrl;

	rm_init_camera(&M);
	io = rm_io(&M);
	M.io = &io;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(plazer_camera_start(&dev, &cam), PLAZER_E_STATE); /* not configured */
	CHECK_EQ(plazer_config_default(&cfg, 16, 8), PLAZER_OK);
	CHECK_EQ(plazer_configure(&dev, &cfg), PLAZER_OK);
	CHECK_EQ(plazer_set_irq(&dev, 1), PLAZER_OK);

	bad = cam;
	bad.format = 3;
	CHECK_EQ(plazer_camera_start(&dev, &bad), PLAZER_E_INVAL);
	bad = cam;
	bad.laser = 3;
	CHECK_EQ(plazer_camera_start(&dev, &bad), PLAZER_E_INVAL);
	bad = cam;
	bad.swap = 2;
	CHECK_EQ(plazer_camera_start(&dev, &bad), PLAZER_E_INVAL);
	bad = cam;
	bad.laser = PLAZER_CAMERA_CTRL_LASER_ALTERNATE; /* no background store in this build */
	CHECK_EQ(plazer_camera_start(&dev, &bad), PLAZER_E_RANGE);
	M.pipe_caps &= ~PLAZER_PIPE_CAPS_PACKETS_MASK;
	CHECK_EQ(plazer_probe(&dev, &io), PLAZER_OK);
	CHECK_EQ(plazer_configure(&dev, &cfg), PLAZER_OK);
	CHECK_EQ(plazer_set_irq(&dev, 1), PLAZER_OK);
	bad = cam;
	bad.stream = 1;
	CHECK_EQ(plazer_camera_start(&dev, &bad), PLAZER_E_RANGE);
	CHECK_EQ(M.camera_ctrl, plazer_camera_ctrl_laser_replace(0u, PLAZER_CAMERA_CTRL_LASER_ON));

	M.status_done = 1; /* stale: a frame of before must not look like the first camera frame */
	CHECK_EQ(plazer_camera_start(&dev, &cam), PLAZER_OK);
	/* SOURCE CAMERA, FORMAT YUV422, SWAP, LASER OFF, STREAM off */
	CHECK_EQ(M.camera_ctrl, 0x00000051u);
	CHECK_EQ(M.status_done, 0);
	CHECK(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK);
	CHECK_EQ(dev.camera_on, 1);
	/* START is refused while the camera is the source: by the core, and by the device */
	CHECK_EQ(plazer_frame_begin(&dev), PLAZER_E_BUSY);
	CHECK(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK);
	rm_write32(&M, PLAZER_CTRL_ADDR, M.ctrl | PLAZER_CTRL_START_MASK);
	CHECK(M.errors & PLAZER_ERRORS_START_BUSY_MASK);
	CHECK_EQ(M.busy, 0);
	CHECK_EQ(plazer_clear_errors(&dev, PLAZER_ERRORS_W1C_MASK), PLAZER_OK);

	for (i = 1; i <= 3; i++) {
		rm_camera_frame(&M);
		CHECK(rm_read32(&M, PLAZER_STATUS_ADDR) & PLAZER_STATUS_IRQ_MASK);
		CHECK(plazer_irq_ack(&io) & PLAZER_STATUS_DONE_MASK);
		CHECK(!(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK)); /* the handler silenced the line */
		CHECK_EQ(plazer_camera_ack(&dev, &ev), PLAZER_OK);
		CHECK(ev.status & PLAZER_STATUS_DONE_MASK);
		CHECK_EQ(ev.done, 1);
		CHECK_EQ(ev.errors, 0);
		CHECK_EQ(M.status_done, 0);
		CHECK(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK); /* re-armed for the next frame */
		CHECK_EQ(plazer_read_frame(&dev, pos, 16 + 8, &written, &fc), PLAZER_OK);
		CHECK_EQ(written, 16 + 8);
		CHECK_EQ(fc, i);
		CHECK_EQ(pos[5], rm_expected_col(&M, 0, 5));
		CHECK_EQ(pos[16 + 7], rm_expected_row(&M, 0, 7));
	}
	/* a frame commits while the positions are copied out: they are two frames', never one's */
	M.commit_after_reads = 3;
	CHECK_EQ(plazer_read_frame(&dev, pos, 16 + 8, &written, &fc), PLAZER_E_AGAIN);
	CHECK_EQ(fc, 4);
	CHECK_EQ(plazer_read_frame(&dev, pos, 16 + 8, &written, &fc), PLAZER_OK);
	CHECK_EQ(pos[0], rm_expected_col(&M, 0, 0));

	/* a sensor frame of the wrong size: ERRORS.CAMERA, acknowledged with CAMERA_STATUS read first */
	M.errors |= PLAZER_ERRORS_CAMERA_MASK;
	M.camera_status = PLAZER_CAMERA_STATUS_SIZE_MISMATCH_MASK;
	M.status_done = 0;
	CHECK_EQ(plazer_camera_ack(&dev, &ev), PLAZER_OK);
	CHECK(!(ev.status & PLAZER_STATUS_DONE_MASK));
	CHECK_EQ(ev.done, 0);
	CHECK_EQ(ev.errors, PLAZER_ERRORS_CAMERA_MASK);
	CHECK_EQ(ev.camera_errors, PLAZER_CAMERA_STATUS_SIZE_MISMATCH_MASK);
	CHECK_EQ(M.errors, 0);
	CHECK_EQ(M.camera_status, 0);

	M.camera_size = plazer_camera_size_height_replace(plazer_camera_size_width_replace(0u, 16), 8);
	M.camera_period = 123456;
	M.camera_dropped = 2;
	M.camera_status = PLAZER_CAMERA_STATUS_OVERFLOW_MASK;
	CHECK_EQ(plazer_camera_status(&dev, &cs), PLAZER_OK);
	CHECK_EQ(cs.ctrl, 0x00000051u);
	CHECK_EQ(cs.errors, PLAZER_CAMERA_STATUS_OVERFLOW_MASK);
	CHECK_EQ(cs.width, 16);
	CHECK_EQ(cs.height, 8);
	CHECK_EQ(cs.period, 123456);
	CHECK_EQ(cs.frames, 4);
	CHECK_EQ(cs.dropped, 2);
	M.camera_status = 0;

	/* a reconfiguration while streaming keeps the interrupt armed */
	cfg.threshold = 90;
	CHECK_EQ(plazer_configure(&dev, &cfg), PLAZER_OK);
	CHECK_EQ(M.threshold, 90);
	CHECK(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK);

	/* stop: back to the host, the laser as it was, interrupts off, the last DONE acknowledged */
	rm_camera_frame(&M);
	CHECK_EQ(plazer_camera_stop(&dev), PLAZER_OK);
	CHECK_EQ(M.camera_ctrl, 0x00000050u);
	CHECK_EQ(M.status_done, 0);
	ctrl = M.ctrl;
	CHECK(!(ctrl & PLAZER_CTRL_IRQ_EN_MASK));
	CHECK_EQ(dev.camera_on, 0);
	rm_camera_frame(&M); /* the sensor keeps sending: dropped, not committed */
	CHECK_EQ(M.camera_dropped, 3);
	CHECK_EQ(M.frame_count, 5);
	fill_random(frame, FRAME_16x8);
	CHECK_EQ(plazer_process_frame(&dev, frame, FRAME_16x8, 100000), PLAZER_OK);
	CHECK_EQ(M.frame_count, 6);

	/* a soft reset leaves the host as the source */
	CHECK_EQ(plazer_camera_start(&dev, &cam), PLAZER_OK);
	CHECK_EQ(plazer_soft_reset(&dev), PLAZER_OK);
	CHECK_EQ(dev.camera_on, 0);
	CHECK_EQ(plazer_camera_ack(&dev, &ev), PLAZER_OK);
	CHECK(!(M.ctrl & PLAZER_CTRL_IRQ_EN_MASK));
	M.io = NULL;
}

static void test_strerror(void)
{
	int e;

	for (e = 0; e >= -13; e--)
		CHECK(strcmp(plazer_strerror(e), "unknown error") != 0);
	CHECK(strcmp(plazer_strerror(-14), "unknown error") == 0);
	CHECK(strcmp(plazer_strerror(1), "unknown error") == 0);
}

int main(void)
{
	test_probe();
	test_config_check();
	test_configure_registers();
	test_values_that_do_not_fit();
	test_frames();
	test_windows();
	test_order_and_bounds();
	test_timeouts_and_errors();
	test_soft_reset_and_status();
	test_sigma();
	test_camera_absent();
	test_sccb();
	test_camera_frames();
	test_strerror();
	printf("%d passed, %d failed\n", passed, failed);
	return failed ? 1 : 0;
}
