// SPDX-License-Identifier: MIT
/*
 * libplazer: the portable driver core (see include/libplazer.h for the contract).
 *
 * Register semantics come from the generated plazer_regs.h (plazer/regmap.py is the source): START
 * arms a frame and expects exactly plazer_pixel_words(W, H) words at the PIXEL port, the FIFO must
 * never be written while full (FIFO_LEVEL == FIFO_DEPTH), DONE and the ERRORS bits are sticky
 * write-1-to-clear, and the IRQ line follows IRQ_EN && (DONE || ERRORS).
 *
 * Interrupts: the interrupt handler (plazer_irq_ack) silences the line by clearing CTRL.IRQ_EN
 * rather than by clearing DONE/ERRORS, so the core still finds every event in the registers; the
 * next START re-enables it.  The core enables IRQ_EN only together with START, after clearing stale
 * DONE/ERRORS.
 */
#ifndef __KERNEL__
#include <math.h>
#include <string.h>
#else
#include <linux/string.h>
#endif

#define PLAZER_REGS_NO_MMIO /* all access goes through the io callbacks */
#include "plazer_regs.h"
#include "libplazer.h"

/* the uapi / config arrays are sized for the spec's maximum; the map must not exceed it */
#if PLAZER_MAX_TAPS > PLAZER_MAX_TAPS_ANY
#error "plazer_regs.h allows more taps than libplazer's arrays hold"
#endif
#if PLAZER_MAX_WINDOWS > PLAZER_MAX_WINDOWS_ANY || PLAZER_MAX_FRAME > PLAZER_MAX_FRAME_ANY
#error "plazer_regs.h allows more windows or a larger frame than libplazer's limits"
#endif

/* every sticky error flag of the map */
#define PLAZER_ALL_ERRORS PLAZER_ERRORS_W1C_MASK

/*
 * Polls of a full FIFO or of STATUS between waits, before a wait hook that reports 0 us counts as 1
 * us.
 */
#define PLAZER_POLL_SLICE_US 100u
/* Field limits, by the names the driver core speaks of (all generated from plazer/regmap.py). */
#define PLAZER_CHANNEL_WEIGHT_MAX PLAZER_CHANNEL_WEIGHTS_R_LIMIT
#define PLAZER_COEF_MAX PLAZER_COEF0_VALUE_LIMIT

static uint32_t rd(const struct plazer_dev *dev, uint32_t addr)
{
	return dev->io.read32(dev->io.ctx, addr);
}

static void wr(const struct plazer_dev *dev, uint32_t addr, uint32_t value)
{
	dev->io.write32(dev->io.ctx, addr, value);
}

/*
 * Acknowledge the sticky events that are set, by writing back exactly the bits read.  On the SoC
 * this is the same as writing all ones; it also never sets a bit on a bus that is plain memory (the
 * emulated-ARM test backs the device with RAM), and leaves bits that rise after the read for the
 * next look.
 */
static void plazer_ack_events(const struct plazer_dev *dev)
{
	uint32_t st = rd(dev, PLAZER_STATUS_ADDR), errs;

	if (st & PLAZER_STATUS_DONE_MASK)
		wr(dev, PLAZER_STATUS_ADDR, PLAZER_STATUS_DONE_MASK);
	errs = rd(dev, PLAZER_ERRORS_ADDR) & PLAZER_ALL_ERRORS;
	if (errs)
		wr(dev, PLAZER_ERRORS_ADDR, errs);
}

const char *plazer_strerror(int err)
{
	switch (err) {
	case PLAZER_OK:
		return "success";
	case PLAZER_E_INVAL:
		return "invalid argument";
	case PLAZER_E_NODEV:
		return "no PLazeR device (ID register mismatch)";
	case PLAZER_E_VERSION:
		return "unsupported register map version";
	case PLAZER_E_TIMEOUT:
		return "timed out waiting for the device";
	case PLAZER_E_BUSY:
		return "device busy";
	case PLAZER_E_HW:
		return "device reported an error";
	case PLAZER_E_STATE:
		return "call out of order";
	case PLAZER_E_RANGE:
		return "value outside the device's capabilities";
	case PLAZER_E_INTR:
		return "interrupted";
	case PLAZER_E_IO:
		return "wait hook failed";
	case PLAZER_E_NACK:
		return "no answer on the SCCB (sensor, power, XCLK or address)";
	case PLAZER_E_NOTSUP:
		return "the device's build lacks it (PIPE_CAPS)";
	case PLAZER_E_AGAIN:
		return "a newer frame was committed during the read";
	default:
		return "unknown error";
	}
}

/*
 * One wait through the hook.  *elapsed accumulates the time waited; a hook that returns without
 * sleeping still advances it by 1 us so every loop in the core terminates.
 */
static int plazer_wait_once(struct plazer_dev *dev, uint32_t max_us, uint32_t *elapsed,
			    uint32_t *events)
{
	uint32_t waited = 0, ev = 0;
	int err = 0;

	if (dev->io.wait)
		err = dev->io.wait(dev->io.ctx, max_us, &waited, &ev);
	if (err)
		return err == PLAZER_E_INTR ? PLAZER_E_INTR : PLAZER_E_IO;
	if (waited == 0)
		waited = 1;
	*elapsed = (*elapsed > 0xffffffffu - waited) ? 0xffffffffu : *elapsed + waited;
	if (events)
		*events |= ev;
	return PLAZER_OK;
}

/* Position fraction bits of a build (spec.Geometry.pos_frac_bits): 16 less its index's bits */
static uint32_t plazer_frac_bits(uint32_t max_width, uint32_t max_height)
{
	uint32_t top = (max_width > max_height ? max_width : max_height) - 1u, bits = 0;

	while (top >> bits)
		bits++;
	return 16u - (bits > 10u ? bits : 10u);
}

int plazer_probe(struct plazer_dev *dev, const struct plazer_io *io)
{
	uint32_t id, ver, caps, pipe, depth;

	if (!dev || !io || !io->read32 || !io->write32)
		return PLAZER_E_INVAL;
	memset(dev, 0, sizeof(*dev));
	dev->io = *io;

	id = rd(dev, PLAZER_ID_ADDR);
	if (id != PLAZER_ID_MAGIC)
		return PLAZER_E_NODEV;
	ver = rd(dev, PLAZER_VERSION_ADDR);
	if (plazer_version_major_extract(ver) != PLAZER_SPEC_VERSION_MAJOR)
		return PLAZER_E_VERSION;
	caps = rd(dev, PLAZER_CAPS_ADDR);
	pipe = rd(dev, PLAZER_PIPE_CAPS_ADDR);
	depth = rd(dev, PLAZER_FIFO_DEPTH_ADDR) & PLAZER_FIFO_DEPTH_VALUE_MASK;

	dev->info.id = id;
	dev->info.version = ver;
	dev->info.version_major = plazer_version_major_extract(ver);
	dev->info.version_minor = plazer_version_minor_extract(ver);
	dev->info.max_width = plazer_caps_max_width_extract(caps);
	dev->info.max_height = plazer_caps_max_height_extract(caps);
	dev->info.taps = plazer_pipe_caps_taps_extract(pipe);
	dev->info.windows = plazer_pipe_caps_windows_extract(pipe);
	dev->info.pos_frac_bits = plazer_pipe_caps_pos_frac_bits_extract(pipe);
	dev->info.fifo_depth = depth;
	dev->info.pipe_caps = pipe;
	dev->info.camera = plazer_pipe_caps_camera_extract(pipe);
	dev->info.background = plazer_pipe_caps_background_extract(pipe);
	dev->info.packets = plazer_pipe_caps_packets_extract(pipe);
	/*
	 * a capability the spec does not allow, or a position format that does not follow from the
	 * frame, means a broken bitstream
	 */
	if (dev->info.max_width < 1 || dev->info.max_width > PLAZER_MAX_FRAME ||
	    dev->info.max_height < 1 || dev->info.max_height > PLAZER_MAX_FRAME ||
	    dev->info.taps < PLAZER_MIN_TAPS || dev->info.taps > PLAZER_MAX_TAPS ||
	    dev->info.taps % 2 == 0 || depth == 0 || dev->info.windows < 1 ||
	    dev->info.windows > PLAZER_MAX_WINDOWS ||
	    dev->info.pos_frac_bits != plazer_frac_bits(dev->info.max_width, dev->info.max_height))
		return PLAZER_E_RANGE;
	dev->info.addr_bytes = plazer_addr_bytes(dev->info.max_width, dev->info.max_height,
						 dev->info.windows);

	/*
	 * leave it idle: drop a frame a previous user left armed, forget stale events, interrupts
	 * off
	 */
	dev->control = rd(dev, PLAZER_CTRL_ADDR) &
		       (PLAZER_CTRL_WEIGHT_MODE_MASK | PLAZER_CTRL_SEGMENT_MODE_MASK);
	if (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK)
		wr(dev, PLAZER_CTRL_ADDR, dev->control | PLAZER_CTRL_ABORT_MASK);
	else
		wr(dev, PLAZER_CTRL_ADDR, dev->control);
	plazer_ack_events(dev);
	dev->probed = 1;
	return PLAZER_OK;
}

int plazer_config_default(struct plazer_config *cfg, uint32_t width, uint32_t height)
{
	/* kernel_from_sigma(1.5, 7, 10): fixed here so the kernel module needs no floating point */
	static const uint32_t k[7] = { 38, 114, 222, 276, 222, 114, 38 };
	unsigned int i;

	if (!cfg)
		return PLAZER_E_INVAL;
	memset(cfg, 0, sizeof(*cfg));
	cfg->width = width;
	cfg->height = height;
	cfg->threshold = PLAZER_THRESHOLD_VALUE_RESET;
	cfg->min_weight = PLAZER_MIN_WEIGHT_VALUE_RESET;
	cfg->channel_weights[0] = PLAZER_CHANNEL_WEIGHTS_R_RESET;
	cfg->channel_weights[1] = PLAZER_CHANNEL_WEIGHTS_G_RESET;
	cfg->channel_weights[2] = PLAZER_CHANNEL_WEIGHTS_B_RESET;
	cfg->taps = 7;
	for (i = 0; i < 7; i++)
		cfg->coef[i] = k[i];
	cfg->shift = PLAZER_COEF_SHIFT_VALUE_RESET;
	cfg->weight_mode = PLAZER_CTRL_WEIGHT_MODE_RESET;
	cfg->segment_mode = PLAZER_CTRL_SEGMENT_MODE_RESET;
	cfg->n_windows = 1;
	cfg->windows[0].x1 = width;
	cfg->windows[0].y1 = height;
	cfg->windows[0].axis = PLAZER_AXIS_BOTH;
	return PLAZER_OK;
}

/* A configuration's windows: 1..PLAZER_MAX_WINDOWS_ANY, one on, every one on inside the frame */
static int plazer_windows_check(const struct plazer_config *cfg)
{
	const struct plazer_window *w;
	uint32_t n, on = 0;

	if (cfg->n_windows < 1 || cfg->n_windows > PLAZER_MAX_WINDOWS_ANY)
		return PLAZER_E_INVAL;
	for (n = 0; n < cfg->n_windows; n++) {
		w = &cfg->windows[n];
		if (w->axis > PLAZER_AXIS_BOTH)
			return PLAZER_E_INVAL;
		if (w->axis == PLAZER_AXIS_OFF)
			continue;
		on++;
		if (w->x0 >= w->x1 || w->x1 > cfg->width || w->y0 >= w->y1 || w->y1 > cfg->height)
			return PLAZER_E_INVAL;
	}
	return on ? PLAZER_OK : PLAZER_E_INVAL;
}

int plazer_window_counts(const struct plazer_config *cfg, uint32_t n, uint32_t *n_cols,
			 uint32_t *n_rows)
{
	const struct plazer_window *w;

	if (!cfg || !n_cols || !n_rows || n >= PLAZER_MAX_WINDOWS_ANY)
		return PLAZER_E_INVAL;
	*n_cols = 0;
	*n_rows = 0;
	if (n >= cfg->n_windows)
		return PLAZER_OK;
	w = &cfg->windows[n];
	if (w->axis & PLAZER_AXIS_COLS)
		*n_cols = w->x1 - w->x0;
	if (w->axis & PLAZER_AXIS_ROWS)
		*n_rows = w->y1 - w->y0;
	return PLAZER_OK;
}

int plazer_config_check(const struct plazer_info *info, const struct plazer_config *cfg)
{
	uint32_t i;

	if (!info || !cfg)
		return PLAZER_E_INVAL;
	if (cfg->width < 1 || cfg->height < 1 || cfg->threshold > PLAZER_THRESHOLD_VALUE_LIMIT ||
	    cfg->min_weight > PLAZER_MIN_WEIGHT_VALUE_LIMIT ||
	    cfg->shift > PLAZER_COEF_SHIFT_VALUE_LIMIT ||
	    cfg->weight_mode > PLAZER_CTRL_WEIGHT_MODE_LIMIT ||
	    cfg->segment_mode > PLAZER_CTRL_SEGMENT_MODE_LIMIT)
		return PLAZER_E_INVAL;
	for (i = 0; i < 3; i++)
		if (cfg->channel_weights[i] > PLAZER_CHANNEL_WEIGHT_MAX)
			return PLAZER_E_INVAL;
	if (cfg->taps < PLAZER_MIN_TAPS || cfg->taps > PLAZER_MAX_TAPS || cfg->taps % 2 == 0)
		return PLAZER_E_INVAL;
	for (i = 0; i < cfg->taps; i++)
		if (cfg->coef[i] > PLAZER_COEF_MAX || cfg->coef[i] != cfg->coef[cfg->taps - 1 - i])
			return PLAZER_E_INVAL;
	if (cfg->width > PLAZER_MAX_FRAME || cfg->height > PLAZER_MAX_FRAME ||
	    plazer_windows_check(cfg))
		return PLAZER_E_INVAL;
	/* valid for the spec, but does this device instance take it? */
	if (cfg->width > info->max_width || cfg->height > info->max_height ||
	    cfg->taps > info->taps || cfg->n_windows > info->windows)
		return PLAZER_E_RANGE;
	return PLAZER_OK;
}

int plazer_configure(struct plazer_dev *dev, const struct plazer_config *cfg)
{
	static const struct plazer_window off;
	const struct plazer_window *w;
	uint32_t half, d, cw, ctrl, errs, n;
	int err;

	if (!dev || !cfg)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	err = plazer_config_check(&dev->info, cfg);
	if (err)
		return err;
	if (dev->in_frame || (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK))
		return PLAZER_E_BUSY;

	wr(dev, PLAZER_FRAME_WIDTH_ADDR, cfg->width);
	wr(dev, PLAZER_FRAME_HEIGHT_ADDR, cfg->height);
	wr(dev, PLAZER_THRESHOLD_ADDR, cfg->threshold);
	wr(dev, PLAZER_MIN_WEIGHT_ADDR, cfg->min_weight);
	cw = plazer_channel_weights_r_replace(0, cfg->channel_weights[0]);
	cw = plazer_channel_weights_g_replace(cw, cfg->channel_weights[1]);
	cw = plazer_channel_weights_b_replace(cw, cfg->channel_weights[2]);
	wr(dev, PLAZER_CHANNEL_WEIGHTS_ADDR, cw);
	wr(dev, PLAZER_COEF_SHIFT_ADDR, cfg->shift);
	/*
	 * COEFd = tap at distance d from the centre; a shorter kernel is zero padded to the
	 * device's taps
	 */
	half = cfg->taps / 2;
	for (d = 0; d < PLAZER_N_COEF; d++)
		wr(dev, PLAZER_COEF_ADDR(d), d <= half ? cfg->coef[half + d] : 0u);
	/* every window the device has: the configured ones, the rest off */
	for (n = 0; n < dev->info.windows; n++) {
		w = n < cfg->n_windows ? &cfg->windows[n] : &off;
		wr(dev, PLAZER_WIN_X_ADDR(n),
		   plazer_win0_x_x1_replace(plazer_win0_x_x0_replace(0u, w->x0), w->x1));
		wr(dev, PLAZER_WIN_Y_ADDR(n),
		   plazer_win0_y_y1_replace(plazer_win0_y_y0_replace(0u, w->y0), w->y1));
		wr(dev, PLAZER_WIN_AXIS_ADDR(n), plazer_win0_axis_axis_replace(0u, w->axis));
	}
	ctrl = plazer_ctrl_weight_mode_replace(0, cfg->weight_mode);
	ctrl = plazer_ctrl_segment_mode_replace(ctrl, cfg->segment_mode);
	/* camera frames keep interrupting: they take the new configuration from the next frame */
	wr(dev, PLAZER_CTRL_ADDR,
	   ctrl | (dev->camera_on && dev->irq_enabled ? PLAZER_CTRL_IRQ_EN_MASK : 0u));
	dev->control = ctrl;
	/* a frame armed by someone else between our BUSY check and the writes would drop them */
	errs = rd(dev, PLAZER_ERRORS_ADDR);
	if (errs & PLAZER_ERRORS_BUSY_WRITE_MASK) {
		wr(dev, PLAZER_ERRORS_ADDR, PLAZER_ERRORS_BUSY_WRITE_MASK);
		return PLAZER_E_BUSY;
	}
	/* values were checked above: only a device narrower than this header refuses one */
	if (errs & PLAZER_ERRORS_BAD_VALUE_MASK) {
		wr(dev, PLAZER_ERRORS_ADDR, PLAZER_ERRORS_BAD_VALUE_MASK);
		return PLAZER_E_HW;
	}
	dev->cfg = *cfg;
	dev->configured = 1;
	return PLAZER_OK;
}

int plazer_set_irq(struct plazer_dev *dev, int enable)
{
	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	dev->irq_enabled = enable ? 1 : 0;
	if (!dev->in_frame)
		wr(dev, PLAZER_CTRL_ADDR, dev->control);
	return PLAZER_OK;
}

int plazer_frame_begin(struct plazer_dev *dev)
{
	uint32_t ctrl, errs;

	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->probed || !dev->configured || dev->in_frame)
		return PLAZER_E_STATE;
	/* the device refuses START while the camera is the source */
	if (dev->camera_on || (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK))
		return PLAZER_E_BUSY;
	/*
	 * events of earlier frames were reported then; clear them so they cannot end or fail this
	 * one
	 */
	plazer_ack_events(dev);
	ctrl = dev->control | PLAZER_CTRL_START_MASK;
	if (dev->irq_enabled)
		ctrl |= PLAZER_CTRL_IRQ_EN_MASK;
	wr(dev, PLAZER_CTRL_ADDR, ctrl);
	errs = rd(dev, PLAZER_ERRORS_ADDR);
	if (errs & (PLAZER_ERRORS_BAD_CONFIG_MASK | PLAZER_ERRORS_START_BUSY_MASK)) {
		wr(dev, PLAZER_CTRL_ADDR, dev->control);
		return PLAZER_E_HW;
	}
	dev->pushed = 0;
	dev->partial = 0;
	dev->in_frame = 1;
	return PLAZER_OK;
}

/* Write n whole words, never more than the FIFO has room for. */
static int plazer_push_words(struct plazer_dev *dev, const uint32_t *words, uint32_t n)
{
	uint32_t room = 0, elapsed = 0, level, i = 0;
	/*
	 * a frame's words drain at one pixel per clock; 100 ms without room means the pipeline is
	 * stuck
	 */
	const uint32_t stuck_us = 100000u;
	int err;

	while (i < n) {
		if (room == 0) {
			level = rd(dev, PLAZER_FIFO_LEVEL_ADDR) & PLAZER_FIFO_LEVEL_VALUE_MASK;
			room = level < dev->info.fifo_depth ? dev->info.fifo_depth - level : 0;
			if (room == 0) {
				if (rd(dev, PLAZER_ERRORS_ADDR) & PLAZER_ALL_ERRORS)
					return PLAZER_E_HW;
				if (elapsed >= stuck_us)
					return PLAZER_E_TIMEOUT;
				err = plazer_wait_once(dev, 0, &elapsed, NULL);
				if (err)
					return err;
				continue;
			}
		}
		wr(dev, PLAZER_PIXEL_ADDR, words[i++]);
		room--;
	}
	return PLAZER_OK;
}

int plazer_push_pixels(struct plazer_dev *dev, const uint8_t *rgb, uint32_t npixels)
{
	uint32_t total, bytes, i, fill, word, nwords, batch[16];
	int err;

	if (!dev || (!rgb && npixels))
		return PLAZER_E_INVAL;
	if (!dev->in_frame)
		return PLAZER_E_STATE;
	total = dev->cfg.width * dev->cfg.height * PLAZER_PIXEL_BYTES;
	if (npixels > (total - dev->pushed) / PLAZER_PIXEL_BYTES)
		return PLAZER_E_INVAL; /* more pixels than the frame has */
	/* a frame the device already dropped (overflow, framing) is not worth pushing further */
	if (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_ERROR_MASK)
		return PLAZER_E_HW;
	bytes = npixels * PLAZER_PIXEL_BYTES;
	i = 0;
	/* top up a word left incomplete by the previous call */
	fill = dev->pushed % 4u;
	word = dev->partial;
	while (fill && fill < 4u && i < bytes) {
		word |= (uint32_t)rgb[i++] << (8u * fill);
		fill++;
	}
	if (fill == 4u) {
		err = plazer_push_words(dev, &word, 1);
		if (err)
			return err;
		word = 0;
		fill = 0;
	}
	/* whole words, batched so the FIFO-room check is amortised */
	nwords = 0;
	while (bytes - i >= 4u) {
		batch[nwords++] = (uint32_t)rgb[i] | (uint32_t)rgb[i + 1] << 8 |
				  (uint32_t)rgb[i + 2] << 16 | (uint32_t)rgb[i + 3] << 24;
		i += 4u;
		if (nwords == 16u) {
			err = plazer_push_words(dev, batch, nwords);
			if (err)
				return err;
			nwords = 0;
		}
	}
	if (nwords) {
		err = plazer_push_words(dev, batch, nwords);
		if (err)
			return err;
	}
	while (i < bytes) {
		word |= (uint32_t)rgb[i++] << (8u * fill);
		fill++;
	}
	dev->partial = word;
	dev->pushed += bytes;
	return PLAZER_OK;
}

int plazer_frame_end(struct plazer_dev *dev, uint32_t timeout_us)
{
	uint32_t total, st, errs, events = 0, elapsed = 0, left;
	int err;

	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->in_frame)
		return PLAZER_E_STATE;
	total = dev->cfg.width * dev->cfg.height * PLAZER_PIXEL_BYTES;
	if (dev->pushed != total)
		/* the frame is incomplete: push the rest or plazer_abort() */
		return PLAZER_E_STATE;
	if (dev->pushed % 4u) {
		err = plazer_push_words(dev, &dev->partial, 1); /* the last word, zero padded */
		if (err)
			return err;
		dev->partial = 0;
		dev->pushed += 4u - dev->pushed % 4u;
	}
	for (;;) {
		st = rd(dev, PLAZER_STATUS_ADDR) | events;
		if (st & PLAZER_STATUS_DONE_MASK)
			break;
		if (st & PLAZER_STATUS_ERROR_MASK) {
			err = PLAZER_E_HW;
			goto out;
		}
		if (elapsed >= timeout_us) {
			err = PLAZER_E_TIMEOUT;
			goto out;
		}
		left = timeout_us - elapsed;
		/* with the interrupt, sleep until it comes; without, poll in slices */
		if (!dev->irq_enabled && left > PLAZER_POLL_SLICE_US)
			left = PLAZER_POLL_SLICE_US;
		err = plazer_wait_once(dev, left, &elapsed, &events);
		if (err)
			goto out;
	}
	errs = rd(dev, PLAZER_ERRORS_ADDR) & PLAZER_ALL_ERRORS;
	err = errs ? PLAZER_E_HW : PLAZER_OK;
	wr(dev, PLAZER_STATUS_ADDR, PLAZER_STATUS_DONE_MASK);
	wr(dev, PLAZER_CTRL_ADDR, dev->control);
	dev->in_frame = 0;
	return err;
out:
	/*
	 * the frame stays armed so the caller can plazer_abort() it (or keep waiting: call again)
	 */
	return err;
}

int plazer_process_frame(struct plazer_dev *dev, const uint8_t *rgb, size_t len,
			 uint32_t timeout_us)
{
	int err, err2;

	if (!dev || !rgb)
		return PLAZER_E_INVAL;
	if (!dev->configured)
		return PLAZER_E_STATE;
	if (len != (size_t)dev->cfg.width * dev->cfg.height * PLAZER_PIXEL_BYTES)
		return PLAZER_E_INVAL;
	err = plazer_frame_begin(dev);
	if (err)
		return err;
	err = plazer_push_pixels(dev, rgb, dev->cfg.width * dev->cfg.height);
	if (!err)
		err = plazer_frame_end(dev, timeout_us);
	if (err && dev->in_frame) {
		err2 = plazer_abort(dev);
		(void)err2; /* the first error is the one to report */
	}
	return err;
}

/*
 * Positions first..first+n-1 of a results area (position k in the half k % 2 of word k / 2), each
 * word read once.
 */
static void plazer_unpack(const struct plazer_dev *dev, uint32_t base, uint32_t first,
			  uint16_t *out, uint32_t n)
{
	uint32_t k, w = 0;

	for (k = first; k < first + n; k++) {
		if (k == first || k % 2u == 0)
			w = rd(dev, base + 4u * (k / 2u));
		out[k - first] = (uint16_t)(k % 2u ? w >> 16 : w & 0xffffu);
	}
}

int plazer_read_window(struct plazer_dev *dev, uint32_t n, uint16_t *cols, uint32_t n_cols,
		       uint16_t *rows, uint32_t n_rows)
{
	const struct plazer_info *in;
	const struct plazer_window *w;
	uint32_t max_cols, max_rows;

	if (!dev || (n_cols && !cols) || (n_rows && !rows))
		return PLAZER_E_INVAL;
	if (!dev->probed || !dev->configured)
		return PLAZER_E_STATE;
	if (dev->in_frame)
		return PLAZER_E_BUSY;
	if (n >= dev->info.windows || plazer_window_counts(&dev->cfg, n, &max_cols, &max_rows))
		return PLAZER_E_INVAL;
	/* the areas hold the window as configured; more entries than that is a caller bug */
	if (n_cols > max_cols || n_rows > max_rows)
		return PLAZER_E_INVAL;
	in = &dev->info;
	w = &dev->cfg.windows[n];
	if (n_cols)
		plazer_unpack(dev, plazer_results_offset(in->max_width, in->max_height, in->windows,
							 n, 0), w->x0, cols, n_cols);
	if (n_rows)
		plazer_unpack(dev, plazer_results_offset(in->max_width, in->max_height, in->windows,
							 n, 1), w->y0, rows, n_rows);
	return PLAZER_OK;
}

int plazer_read_results(struct plazer_dev *dev, uint16_t *cols, uint32_t n_cols, uint16_t *rows,
			uint32_t n_rows)
{
	return plazer_read_window(dev, 0, cols, n_cols, rows, n_rows);
}

int plazer_read_positions(struct plazer_dev *dev, uint16_t *out, uint32_t len, uint32_t *written)
{
	uint32_t n, nc, nr, total = 0;
	int err;

	if (!dev || !written || (len && !out))
		return PLAZER_E_INVAL;
	*written = 0;
	if (!dev->probed || !dev->configured)
		return PLAZER_E_STATE;
	for (n = 0; n < dev->cfg.n_windows; n++) {
		err = plazer_window_counts(&dev->cfg, n, &nc, &nr);
		if (err)
			return err;
		total += nc + nr;
	}
	if (total > len)
		return PLAZER_E_RANGE;
	for (n = 0; n < dev->cfg.n_windows; n++) {
		err = plazer_window_counts(&dev->cfg, n, &nc, &nr);
		if (!err)
			err = plazer_read_window(dev, n, out, nc, out + nc, nr);
		if (err)
			return err;
		out += nc + nr;
	}
	*written = total;
	return PLAZER_OK;
}

int plazer_read_status(struct plazer_dev *dev, struct plazer_status *st)
{
	if (!dev || !st)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	st->status = rd(dev, PLAZER_STATUS_ADDR);
	st->errors = rd(dev, PLAZER_ERRORS_ADDR);
	st->frame_count = rd(dev, PLAZER_FRAME_COUNT_ADDR);
	st->cycles = rd(dev, PLAZER_CYCLES_ADDR);
	st->stall_cycles = rd(dev, PLAZER_STALL_CYCLES_ADDR);
	st->fifo_level = rd(dev, PLAZER_FIFO_LEVEL_ADDR) & PLAZER_FIFO_LEVEL_VALUE_MASK;
	return PLAZER_OK;
}

int plazer_read_errors(struct plazer_dev *dev, uint32_t *errors)
{
	if (!dev || !errors)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	*errors = rd(dev, PLAZER_ERRORS_ADDR);
	return PLAZER_OK;
}

int plazer_clear_errors(struct plazer_dev *dev, uint32_t mask)
{
	if (!dev || (mask & ~PLAZER_ALL_ERRORS))
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	wr(dev, PLAZER_ERRORS_ADDR, mask);
	return PLAZER_OK;
}

int plazer_abort(struct plazer_dev *dev)
{
	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	wr(dev, PLAZER_CTRL_ADDR, dev->control | PLAZER_CTRL_ABORT_MASK);
	/* pixels already in flight may still flag errors; the next frame_begin clears them */
	if (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_DONE_MASK)
		wr(dev, PLAZER_STATUS_ADDR, PLAZER_STATUS_DONE_MASK);
	dev->in_frame = 0;
	dev->pushed = 0;
	dev->partial = 0;
	return (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK) ? PLAZER_E_HW : PLAZER_OK;
}

int plazer_soft_reset(struct plazer_dev *dev)
{
	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	wr(dev, PLAZER_CTRL_ADDR, PLAZER_CTRL_SOFT_RESET_MASK);
	/* every register is back at its reset value: the configuration must be written again */
	dev->control = PLAZER_CTRL_RESET &
		       (PLAZER_CTRL_WEIGHT_MODE_MASK | PLAZER_CTRL_SEGMENT_MODE_MASK);
	dev->configured = 0;
	dev->in_frame = 0;
	dev->camera_on = 0; /* CAMERA_CTRL.SOURCE is back at HOST */
	dev->pushed = 0;
	dev->partial = 0;
	if (rd(dev, PLAZER_ID_ADDR) != PLAZER_ID_MAGIC)
		return PLAZER_E_HW;
	return (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK) ? PLAZER_E_HW : PLAZER_OK;
}

/* ---- camera builds --------------------------------------------------------------------------- */

/* one byte on the SCCB: a register address of an 8-bit sensor, a value */
#define PLAZER_SCCB_BYTE_MAX PLAZER_SCCB_CMD_DATA_LIMIT

static int plazer_need_camera(const struct plazer_dev *dev)
{
	if (!dev)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	return dev->info.camera ? PLAZER_OK : PLAZER_E_NOTSUP;
}

/* Poll SCCB_STATUS until BUSY clears (at most PLAZER_SCCB_TIMEOUT_US); *st: the last value read */
static int plazer_sccb_idle(struct plazer_dev *dev, uint32_t *st)
{
	uint32_t elapsed = 0;
	int err;

	for (;;) {
		*st = rd(dev, PLAZER_SCCB_STATUS_ADDR);
		if (!(*st & PLAZER_SCCB_STATUS_BUSY_MASK))
			return PLAZER_OK;
		if (elapsed >= PLAZER_SCCB_TIMEOUT_US)
			return PLAZER_E_TIMEOUT;
		/* an access takes a few hundred microseconds at 100 kHz; no interrupt comes */
		err = plazer_wait_once(dev, 0, &elapsed, NULL);
		if (err)
			return err;
	}
}

static int plazer_sccb_access(struct plazer_dev *dev, uint32_t device, int wide, uint32_t reg,
			      uint32_t op, uint32_t value, uint32_t *got)
{
	uint32_t st, cmd;
	int err;

	/* what no register can carry is wrong on every build; then whether this one has the bus */
	if (device > PLAZER_SCCB_DEVICE_ADDRESS_LIMIT || value > PLAZER_SCCB_CMD_DATA_LIMIT ||
	    reg > (wide ? PLAZER_SCCB_CMD_REG_LIMIT : PLAZER_SCCB_BYTE_MAX))
		return PLAZER_E_INVAL;
	err = plazer_need_camera(dev);
	if (err)
		return err;
	/* a GO while BUSY is ignored: let an access still under way finish first */
	err = plazer_sccb_idle(dev, &st);
	if (err)
		return err;
	cmd = plazer_sccb_device_address_replace(0u, device);
	wr(dev, PLAZER_SCCB_DEVICE_ADDR, plazer_sccb_device_wide_replace(cmd, wide ? 1u : 0u));
	cmd = plazer_sccb_cmd_reg_replace(0u, reg);
	cmd = plazer_sccb_cmd_data_replace(cmd, value);
	cmd = plazer_sccb_cmd_op_replace(cmd, op);
	wr(dev, PLAZER_SCCB_CMD_ADDR, plazer_sccb_cmd_go_replace(cmd, 1u));
	err = plazer_sccb_idle(dev, &st);
	if (err)
		return err;
	if (st & PLAZER_SCCB_STATUS_NACK_MASK)
		return PLAZER_E_NACK;
	if (got)
		*got = plazer_sccb_status_data_extract(st);
	return PLAZER_OK;
}

int plazer_sccb_write(struct plazer_dev *dev, uint32_t device, int wide, uint32_t reg,
		      uint32_t value)
{
	return plazer_sccb_access(dev, device, wide, reg, PLAZER_SCCB_CMD_OP_WRITE, value, NULL);
}

int plazer_sccb_read(struct plazer_dev *dev, uint32_t device, int wide, uint32_t reg,
		     uint32_t *value)
{
	if (!value)
		return PLAZER_E_INVAL;
	return plazer_sccb_access(dev, device, wide, reg, PLAZER_SCCB_CMD_OP_READ, 0u, value);
}

int plazer_camera_check(const struct plazer_info *info, const struct plazer_camera *cam)
{
	if (!info || !cam)
		return PLAZER_E_INVAL;
	if (cam->format != PLAZER_CAMERA_CTRL_FORMAT_RGB565 &&
	    cam->format != PLAZER_CAMERA_CTRL_FORMAT_YUV422 &&
	    cam->format != PLAZER_CAMERA_CTRL_FORMAT_RAW8_RED)
		return PLAZER_E_INVAL;
	if (cam->laser != PLAZER_CAMERA_CTRL_LASER_OFF &&
	    cam->laser != PLAZER_CAMERA_CTRL_LASER_ON &&
	    cam->laser != PLAZER_CAMERA_CTRL_LASER_ALTERNATE)
		return PLAZER_E_INVAL;
	if (cam->swap > PLAZER_CAMERA_CTRL_SWAP_LIMIT ||
	    cam->stream > PLAZER_CAMERA_CTRL_STREAM_LIMIT)
		return PLAZER_E_INVAL;
	if (!info->camera)
		return PLAZER_E_NOTSUP;
	/* valid settings this build cannot do */
	if ((cam->laser == PLAZER_CAMERA_CTRL_LASER_ALTERNATE && !info->background) ||
	    (cam->stream && !info->packets))
		return PLAZER_E_RANGE;
	return PLAZER_OK;
}

/* CAMERA_CTRL as it is with SOURCE = HOST and STREAM off (format, swap and laser kept) */
static uint32_t plazer_camera_host_ctrl(const struct plazer_dev *dev)
{
	uint32_t cc = rd(dev, PLAZER_CAMERA_CTRL_ADDR);

	cc = plazer_camera_ctrl_source_replace(cc, PLAZER_CAMERA_CTRL_SOURCE_HOST);
	return plazer_camera_ctrl_stream_replace(cc, 0u);
}

int plazer_camera_start(struct plazer_dev *dev, const struct plazer_camera *cam)
{
	uint32_t cc, errs;
	int err = plazer_need_camera(dev);

	if (err)
		return err;
	err = plazer_camera_check(&dev->info, cam);
	if (err)
		return err;
	if (!dev->configured)
		return PLAZER_E_STATE;
	if (dev->in_frame)
		return PLAZER_E_BUSY;
	/* SOURCE is refused while a host frame is BUSY */
	if (!dev->camera_on && (rd(dev, PLAZER_STATUS_ADDR) & PLAZER_STATUS_BUSY_MASK))
		return PLAZER_E_BUSY;
	plazer_ack_events(dev);
	cc = plazer_camera_ctrl_source_replace(0u, PLAZER_CAMERA_CTRL_SOURCE_CAMERA);
	cc = plazer_camera_ctrl_format_replace(cc, cam->format);
	cc = plazer_camera_ctrl_swap_replace(cc, cam->swap);
	cc = plazer_camera_ctrl_laser_replace(cc, cam->laser);
	cc = plazer_camera_ctrl_stream_replace(cc, cam->stream);
	wr(dev, PLAZER_CAMERA_CTRL_ADDR, cc);
	errs = rd(dev, PLAZER_ERRORS_ADDR);
	if (errs & (PLAZER_ERRORS_BAD_VALUE_MASK | PLAZER_ERRORS_BUSY_WRITE_MASK)) {
		wr(dev, PLAZER_ERRORS_ADDR,
		   errs & (PLAZER_ERRORS_BAD_VALUE_MASK | PLAZER_ERRORS_BUSY_WRITE_MASK));
		return PLAZER_E_HW;
	}
	dev->camera_on = 1;
	wr(dev, PLAZER_CTRL_ADDR, dev->control | (dev->irq_enabled ? PLAZER_CTRL_IRQ_EN_MASK : 0u));
	return PLAZER_OK;
}

int plazer_camera_stop(struct plazer_dev *dev)
{
	int err = plazer_need_camera(dev);

	if (err)
		return err;
	wr(dev, PLAZER_CAMERA_CTRL_ADDR, plazer_camera_host_ctrl(dev));
	dev->camera_on = 0;
	wr(dev, PLAZER_CTRL_ADDR, dev->control);
	/* the last camera frame's DONE must not end the next host frame */
	plazer_ack_events(dev);
	return PLAZER_OK;
}

int plazer_camera_status(struct plazer_dev *dev, struct plazer_camera_status *cs)
{
	uint32_t size;
	int err = plazer_need_camera(dev);

	if (err)
		return err;
	if (!cs)
		return PLAZER_E_INVAL;
	cs->ctrl = rd(dev, PLAZER_CAMERA_CTRL_ADDR);
	cs->errors = rd(dev, PLAZER_CAMERA_STATUS_ADDR);
	size = rd(dev, PLAZER_CAMERA_SIZE_ADDR);
	cs->width = plazer_camera_size_width_extract(size);
	cs->height = plazer_camera_size_height_extract(size);
	cs->period = rd(dev, PLAZER_CAMERA_PERIOD_ADDR);
	cs->frames = rd(dev, PLAZER_CAMERA_FRAMES_ADDR);
	cs->dropped = rd(dev, PLAZER_CAMERA_DROPPED_ADDR);
	return PLAZER_OK;
}

int plazer_camera_ack(struct plazer_dev *dev, struct plazer_camera_events *ev)
{
	int err = plazer_need_camera(dev);

	if (err)
		return err;
	if (!ev)
		return PLAZER_E_INVAL;
	ev->status = rd(dev, PLAZER_STATUS_ADDR);
	ev->done = plazer_status_done_extract(ev->status);
	if (ev->done)
		wr(dev, PLAZER_STATUS_ADDR, PLAZER_STATUS_DONE_MASK);
	ev->errors = rd(dev, PLAZER_ERRORS_ADDR) & PLAZER_ALL_ERRORS;
	/* CAMERA_STATUS is cleared with ERRORS.CAMERA: read it first */
	ev->camera_errors = (ev->errors & PLAZER_ERRORS_CAMERA_MASK) ?
			    rd(dev, PLAZER_CAMERA_STATUS_ADDR) : 0u;
	if (ev->errors)
		wr(dev, PLAZER_ERRORS_ADDR, ev->errors);
	if (dev->camera_on && dev->irq_enabled)
		wr(dev, PLAZER_CTRL_ADDR, dev->control | PLAZER_CTRL_IRQ_EN_MASK);
	return PLAZER_OK;
}

int plazer_read_frame(struct plazer_dev *dev, uint16_t *out, uint32_t len, uint32_t *written,
		      uint32_t *frame_count)
{
	uint32_t before;
	int err;

	if (!dev || !frame_count)
		return PLAZER_E_INVAL;
	if (!dev->probed)
		return PLAZER_E_STATE;
	before = rd(dev, PLAZER_FRAME_COUNT_ADDR);
	err = plazer_read_positions(dev, out, len, written);
	if (err)
		return err;
	*frame_count = rd(dev, PLAZER_FRAME_COUNT_ADDR);
	return *frame_count == before ? PLAZER_OK : PLAZER_E_AGAIN;
}

uint32_t plazer_irq_ack(const struct plazer_io *io)
{
	uint32_t st, ctrl;

	st = io->read32(io->ctx, PLAZER_STATUS_ADDR);
	if (!(st & PLAZER_STATUS_IRQ_MASK))
		return 0;
	/* pulse fields read as 0, so writing back what we read only drops IRQ_EN */
	ctrl = io->read32(io->ctx, PLAZER_CTRL_ADDR);
	io->write32(io->ctx, PLAZER_CTRL_ADDR, ctrl & ~PLAZER_CTRL_IRQ_EN_MASK);
	return st & (PLAZER_STATUS_DONE_MASK | PLAZER_STATUS_ERROR_MASK | PLAZER_STATUS_IRQ_MASK);
}

#ifndef __KERNEL__
int plazer_kernel_from_sigma(double sigma, uint32_t taps, uint32_t shift, uint32_t *coef)
{
	/*
	 * the same operations in the same order as plazer.model.kernel_from_sigma, so the doubles
	 * agree
	 */
	double g[PLAZER_MAX_TAPS_ANY / 2 + 1], sum = 0.0, total, scale;
	int32_t side[PLAZER_MAX_TAPS_ANY / 2 + 1], centre, acc = 0;
	uint32_t half, d, i;

	if (!coef || taps < PLAZER_MIN_TAPS || taps > PLAZER_MAX_TAPS_ANY || taps % 2 == 0)
		return PLAZER_E_INVAL;
	if (!isfinite(sigma) || !(sigma > 0.0))
		return PLAZER_E_INVAL;
	if (shift < PLAZER_KERNEL_SHIFT_MIN || shift > PLAZER_KERNEL_SHIFT_MAX)
		return PLAZER_E_INVAL;
	half = taps / 2;
	for (d = 0; d <= half; d++)
		g[d] = exp(-(double)(d * d) / (2.0 * sigma * sigma));
	for (d = 1; d <= half; d++)
		sum += g[d];
	total = g[0] + 2.0 * sum;
	scale = (double)(1u << shift);
	for (d = 1; d <= half; d++) {
		side[d] = (int32_t)floor(g[d] / total * scale + 0.5);
		acc += side[d];
	}
	centre = (int32_t)(1u << shift) - 2 * acc;
	/*
	 * rounding a nearly flat kernel can leave the centre below its neighbours (model.py does
	 * the same)
	 */
	while (half && centre < side[1]) {
		for (d = half; d >= 1; d--)
			if (side[d] == side[1])
				break;
		side[d] -= 1;
		centre += 2;
	}
	if (centre < 0 || (uint32_t)centre > PLAZER_COEF_MAX)
		return PLAZER_E_RANGE;
	coef[half] = (uint32_t)centre;
	for (d = 1; d <= half; d++) {
		coef[half - d] = (uint32_t)side[d];
		coef[half + d] = (uint32_t)side[d];
	}
	for (i = taps; i < PLAZER_MAX_TAPS_ANY; i++)
		coef[i] = 0;
	return PLAZER_OK;
}
#endif
