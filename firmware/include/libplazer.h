/* SPDX-License-Identifier: MIT */
/*
 * libplazer: portable C99 driver core for the PLazeR laser-line SoC peripheral.
 *
 * The core never allocates, never aborts and never touches hardware directly: every register access
 * goes through the read32/write32 callbacks of struct plazer_io, and every wait through its wait
 * hook.  That is what lets the same object code run in the Linux kernel module (readl/writel + a
 * completion), in the user-space tool (an mmap of /dev/uio* or /dev/mem), in the unit tests (a
 * register-window model) and linked against the compiled Verilator simulation of the SoC (firmware
 * in the loop).
 *
 * Every function returns PLAZER_OK (0) or a negative enum plazer_err value.
 */
#ifndef LIBPLAZER_H
#define LIBPLAZER_H

#ifdef __KERNEL__
#include <linux/types.h>
#else
#include <stddef.h>
#include <stdint.h>
#endif

#ifdef __cplusplus
extern "C" {
#endif

#define PLAZER_MAX_TAPS_ANY 15 /* largest kernel any device may have (spec.MAX_TAPS) */
#define PLAZER_MAX_WINDOWS_ANY 4 /* most windows any device may have (spec.MAX_WINDOWS) */
#define PLAZER_MAX_FRAME_ANY 4096 /* largest width or height of any device (spec.MAX_FRAME) */

/* Axis of a measurement window (spec.WindowAxis): which results it gives */
enum plazer_axis {
	PLAZER_AXIS_OFF = 0,
	PLAZER_AXIS_COLS = 1,   /* one position per column of the window (a horizontal line) */
	PLAZER_AXIS_ROWS = 2,   /* one position per row of the window (a vertical line) */
	PLAZER_AXIS_BOTH = 3
};

enum plazer_err {
	PLAZER_OK = 0,
	PLAZER_E_INVAL = -1,    /* an argument is out of range or NULL */
	PLAZER_E_NODEV = -2,    /* the ID register does not hold the PLazeR magic */
	/* register map major version is not the one this core was built for */
	PLAZER_E_VERSION = -3,
	PLAZER_E_TIMEOUT = -4,  /* the device did not finish in time */
	PLAZER_E_BUSY = -5,     /* the device is processing a frame */
	/* the device flagged an error (read them with plazer_read_errors) */
	PLAZER_E_HW = -6,
	PLAZER_E_STATE = -7,    /* call out of order: not probed, not configured, no frame begun */
	/* a value exceeds what this device instance supports (capabilities) */
	PLAZER_E_RANGE = -8,
	PLAZER_E_INTR = -9,     /* the wait hook was interrupted (e.g. a signal) */
	PLAZER_E_IO = -10,      /* the wait hook failed */
	/* nobody answered on the SCCB (no sensor, no power or XCLK, wrong address) */
	PLAZER_E_NACK = -11,
	/* the device's build lacks it (PIPE_CAPS: camera input, background store, packet output) */
	PLAZER_E_NOTSUP = -12,
	/* a newer frame was committed while the results were read: they are not one frame's */
	PLAZER_E_AGAIN = -13
};

/* Register access and waiting, supplied by the environment. */
struct plazer_io {
	uint32_t (*read32)(void *ctx, uint32_t offset);
	void (*write32)(void *ctx, uint32_t offset, uint32_t value);
	/*
	 * Wait until the device interrupts or max_us microseconds have passed, whichever is first.
	 * Store the time actually waited in *waited_us (the core's timeouts are sums of these, so a
	 * hook that returns early without sleeping must report 0 and the core will still reach its
	 * timeout by the polling count below).  An interrupt handler that had to acknowledge status
	 * bits to silence the line reports them in *events; they are merged into the status the
	 * core sees.  Return 0, or PLAZER_E_INTR/PLAZER_E_IO. May be NULL: the core then busy-polls
	 * and counts each poll as 1 us.
	 */
	int (*wait)(void *ctx, uint32_t max_us, uint32_t *waited_us, uint32_t *events);
	void *ctx;
};

/* What probe found. */
struct plazer_info {
	uint32_t id;
	uint32_t version;       /* raw version register */
	uint32_t version_major;
	uint32_t version_minor;
	uint32_t max_width;
	uint32_t max_height;
	uint32_t taps;          /* taps the device was elaborated for */
	uint32_t windows;       /* measurement windows the device was elaborated for */
	uint32_t pos_frac_bits; /* fraction bits of every position (6: Q10.6, 5: Q11.5, 4: Q12.4) */
	uint32_t fifo_depth;    /* pixel FIFO entries */
	uint32_t addr_bytes;    /* the device's address space (registers and results) */
	uint32_t pipe_caps;     /* raw PIPE_CAPS */
	uint32_t camera;        /* 1: a camera input (CAMERA_* and SCCB_* registers) */
	uint32_t background;    /* 1: a background store (CAMERA_CTRL.LASER = ALTERNATE) */
	uint32_t packets;       /* 1: a results-packet output (CAMERA_CTRL.STREAM) */
};

/* A measurement window: the half-open rectangle [x0, x1) x [y0, y1) of frame pixels */
struct plazer_window {
	uint32_t x0;
	uint32_t y0;
	uint32_t x1;
	uint32_t y1;
	uint32_t axis; /* enum plazer_axis */
};

/* Everything a frame is processed with (what plazer.model.Config holds, plus the frame size). */
struct plazer_config {
	uint32_t width;
	uint32_t height;
	uint32_t threshold;          /* 0..255 */
	uint32_t min_weight;         /* 0..2^18-1 */
	uint32_t channel_weights[3]; /* r, g, b; 0..256 */
	/* odd, 3..device taps; the kernel is zero-padded to the device's taps */
	uint32_t taps;
	uint32_t coef[PLAZER_MAX_TAPS_ANY]; /* full symmetric kernel, coef[0..taps-1] */
	uint32_t shift;              /* 0..15 */
	uint32_t weight_mode;        /* 0 sub-pixel, 1 binary (spec.WeightMode) */
	uint32_t segment_mode;       /* 0 all, 1 strongest (spec.SegmentMode) */
	/* windows[0..n_windows-1] go to WIN0.., the device's others are off; 1..device windows */
	uint32_t n_windows;
	struct plazer_window windows[PLAZER_MAX_WINDOWS_ANY];
};

/* Status snapshot for tools and the ioctl. */
struct plazer_status {
	uint32_t status;       /* raw status register */
	uint32_t errors;       /* raw sticky error register */
	uint32_t frame_count;
	uint32_t cycles;       /* cycles of the last frame */
	uint32_t stall_cycles; /* of which the pipeline waited for pixels */
	uint32_t fifo_level;
};

struct plazer_dev {
	struct plazer_io io;
	struct plazer_info info;
	struct plazer_config cfg;
	/* mode bits of the control register (what every CTRL write carries) */
	uint32_t control;
	/* bytes of the current frame pushed (including those still in partial) */
	uint32_t pushed;
	uint32_t partial;      /* bytes of an incomplete pixel-port word, little-endian */
	uint8_t probed;
	uint8_t configured;
	uint8_t in_frame;
	uint8_t irq_enabled;
	uint8_t camera_on;     /* the camera is the frame source (plazer_camera_start) */
};

/* How the camera input takes the sensor's frames (CAMERA_CTRL); the size is the configuration's. */
struct plazer_camera {
	uint32_t format; /* PLAZER_CAMERA_CTRL_FORMAT_RGB565, _YUV422 or _RAW8_RED */
	uint32_t swap;   /* 1: each pixel's two bytes in the other order */
	uint32_t laser;  /* PLAZER_CAMERA_CTRL_LASER_OFF, _ON, _ALTERNATE (a background store) */
	uint32_t stream; /* 1: every frame's results as a packet too (needs a packet output) */
};

/* What the camera input measured and counted. */
struct plazer_camera_status {
	uint32_t ctrl;    /* raw CAMERA_CTRL */
	uint32_t errors;  /* raw CAMERA_STATUS (SIZE_MISMATCH, OVERFLOW) */
	uint32_t width;   /* CAMERA_SIZE: the sensor's latest complete frame */
	uint32_t height;
	uint32_t period;  /* CAMERA_PERIOD: pipeline clocks between the last two VSYNCs */
	uint32_t frames;  /* CAMERA_FRAMES */
	uint32_t dropped; /* CAMERA_DROPPED */
};

/* What plazer_camera_ack found (and acknowledged) */
struct plazer_camera_events {
	uint32_t done;          /* 1: STATUS.DONE was set, a camera frame was committed */
	uint32_t status;        /* STATUS as read */
	uint32_t errors;        /* the ERRORS flags that were set (now cleared) */
	uint32_t camera_errors; /* CAMERA_STATUS when ERRORS.CAMERA was among them, else 0 */
};

const char *plazer_strerror(int err);

/* Check ID and version, read the capabilities, leave the device idle with interrupts off. */
int plazer_probe(struct plazer_dev *dev, const struct plazer_io *io);
/*
 * Fill a default configuration for a width x height frame (spec defaults; kernel from sigma 1.5, 7
 * taps; one window over the whole frame with both axes).
 */
int plazer_config_default(struct plazer_config *cfg, uint32_t width, uint32_t height);
/*
 * Check a configuration against the spec and a device's capabilities without touching the device.
 */
int plazer_config_check(const struct plazer_info *info, const struct plazer_config *cfg);
/* Validate against the spec and the device's capabilities, then program every register. */
int plazer_configure(struct plazer_dev *dev, const struct plazer_config *cfg);
int plazer_set_irq(struct plazer_dev *dev, int enable);

/*
 * Frame in pieces (the kernel copies user memory in chunks): begin, push pixels, end (wait +
 * check).
 */
int plazer_frame_begin(struct plazer_dev *dev);
int plazer_push_pixels(struct plazer_dev *dev, const uint8_t *rgb, uint32_t npixels);
int plazer_frame_end(struct plazer_dev *dev, uint32_t timeout_us);
/* The whole frame in one call: rgb holds width*height RGB888 pixels, row-major. */
int plazer_process_frame(struct plazer_dev *dev, const uint8_t *rgb, size_t len,
			 uint32_t timeout_us);

/*
 * Positions of window n of the last finished frame (info.pos_frac_bits fraction bits, 0xFFFF = no
 * return): cols[i] is frame column x0 + i, rows[i] frame row y0 + i; n_cols/n_rows entries are
 * read, at most the window's (0 for an axis it does not have).
 */
int plazer_read_window(struct plazer_dev *dev, uint32_t n, uint16_t *cols, uint32_t n_cols,
		       uint16_t *rows, uint32_t n_rows);
/* plazer_read_window of window 0 */
int plazer_read_results(struct plazer_dev *dev, uint16_t *cols, uint32_t n_cols, uint16_t *rows,
			uint32_t n_rows);
/* Column and row results of window n under the configuration (0 for an axis it does not have) */
int plazer_window_counts(const struct plazer_config *cfg, uint32_t n, uint32_t *n_cols,
			 uint32_t *n_rows);
/*
 * Every result of the last finished frame in the pipeline's order: for each window that is on, its
 * columns (if it has COLS), then its rows (if it has ROWS).  *written = entries stored; more than
 * len is PLAZER_E_RANGE and nothing is read.
 */
int plazer_read_positions(struct plazer_dev *dev, uint16_t *out, uint32_t len, uint32_t *written);
int plazer_read_status(struct plazer_dev *dev, struct plazer_status *st);
int plazer_read_errors(struct plazer_dev *dev, uint32_t *errors);
int plazer_clear_errors(struct plazer_dev *dev, uint32_t mask);
int plazer_abort(struct plazer_dev *dev);
int plazer_soft_reset(struct plazer_dev *dev);

/*
 * Camera builds (info.camera; every call below returns PLAZER_E_NOTSUP on a build without).
 *
 * One sensor register access through SCCB_DEVICE / SCCB_CMD / SCCB_STATUS: device is the 7-bit
 * address, wide 1 for 16-bit register addresses.  SCCB_STATUS is polled through the wait hook (as
 * the full FIFO is) until BUSY clears, for at most PLAZER_SCCB_TIMEOUT_US (PLAZER_E_TIMEOUT); a
 * NACK is PLAZER_E_NACK.
 */
#define PLAZER_SCCB_TIMEOUT_US 20000u
int plazer_sccb_write(struct plazer_dev *dev, uint32_t device, int wide, uint32_t reg,
		      uint32_t value);
int plazer_sccb_read(struct plazer_dev *dev, uint32_t device, int wide, uint32_t reg,
		     uint32_t *value);
/* Check camera settings against the register map and the device's build, without touching it. */
int plazer_camera_check(const struct plazer_info *info, const struct plazer_camera *cam);
/*
 * Make the camera the frame source with the configuration programmed by plazer_configure (its frame
 * size and windows): every sensor frame's results are committed to the windows with STATUS.DONE,
 * FRAME_COUNT and (plazer_set_irq) the interrupt, as a host frame's.  Stale DONE/ERRORS are cleared
 * first.
 */
int plazer_camera_start(struct plazer_dev *dev, const struct plazer_camera *cam);
/* Back to host frames (the frame in the pipeline dropped, the laser as it is), IRQ_EN off */
int plazer_camera_stop(struct plazer_dev *dev);
int plazer_camera_status(struct plazer_dev *dev, struct plazer_camera_status *cs);
/*
 * After a camera interrupt (the line silenced by plazer_irq_ack): acknowledge DONE and exactly the
 * ERRORS flags that are set, then re-arm IRQ_EN while the camera is on, so the next frame
 * interrupts again.
 */
int plazer_camera_ack(struct plazer_dev *dev, struct plazer_camera_events *ev);
/*
 * plazer_read_positions of one committed frame: FRAME_COUNT is read before and after, and if it
 * moved (a newer frame was committed during the read) the positions are a mix of two frames and the
 * answer is PLAZER_E_AGAIN.  *frame_count is the frame's FRAME_COUNT.
 */
int plazer_read_frame(struct plazer_dev *dev, uint16_t *out, uint32_t len, uint32_t *written,
		      uint32_t *frame_count);

/*
 * Interrupt handler body: read the status, acknowledge (W1C) what raised the line, return those
 * bits (0 if the device did not interrupt).  Touches no core state, so it is safe in hard-IRQ
 * context while a process-context call is waiting.
 */
uint32_t plazer_irq_ack(const struct plazer_io *io);

#ifndef __KERNEL__
/*
 * Kernel coefficients from sigma, exactly as plazer.model.kernel_from_sigma computes them (same
 * double arithmetic, same order of operations, round half up).  Floating point, so not in the
 * kernel module: the module takes coefficients, the user-space side computes them.
 */
int plazer_kernel_from_sigma(double sigma, uint32_t taps, uint32_t shift, uint32_t *coef);
#endif

#ifdef __cplusplus
}
#endif

#endif /* LIBPLAZER_H */
