/* SPDX-License-Identifier: MIT */
/*
 * A register-window model of the PLazeR SoC for the driver core's unit tests.
 *
 * It follows the documented bus semantics of plazer/regmap.py (the same source as plazer_regs.h): RO/RW/
 * W1C/PULSE/WO fields, configuration locked while BUSY (BUSY_WRITE), START refused when unconfigured
 * (BAD_CONFIG) or busy (START_BUSY), a pixel FIFO of a chosen depth that drains a chosen number of words per
 * tick and overflows when written full, unmapped addresses, and IRQ = IRQ_EN && (DONE || ERRORS).  It does
 * not run the image pipeline: when a frame's last word has drained it commits results that are a function
 * of the received bytes, per window and only where the window has results, so tests can check the pixel
 * packing, the window registers and the results unpacking.  It models the build the header was generated
 * for (PLAZER_MAX_WIDTH x PLAZER_MAX_HEIGHT, PLAZER_WINDOWS windows); CAPS and PIPE_CAPS are knobs.  The real
 * pipeline is checked against plazer.model by the firmware-in-the-loop run on the Verilator SoC.
 */
#ifndef REGMODEL_H
#define REGMODEL_H

#include <stddef.h>
#include <stdint.h>

#include "libplazer.h"
#include "plazer_regs.h"

#define RM_MAX_BYTES (PLAZER_MAX_WIDTH * PLAZER_MAX_HEIGHT * 3u + 4u)

struct regmodel {
	/* knobs the tests set */
	uint32_t id, version, caps, pipe_caps, fifo_depth;
	uint32_t drain_per_tick;   /* FIFO words consumed per tick (0: stuck) */
	uint32_t done_delay_ticks; /* ticks from the last word to DONE */
	int never_done;            /* the pipeline swallows the frame and never commits */
	uint32_t inject_error_at;  /* raise ERRORS.FRAMING when this many words were consumed (0 = never) */
	int isr;                   /* the wait hook plays interrupt handler (plazer_irq_ack) */
	int wait_ret;              /* what the wait hook returns (to test PLAZER_E_INTR) */

	/* registers */
	uint32_t ctrl, status_done, errors, pipe_errors;
	uint32_t width, height, threshold, min_weight, channel_weights, coef_shift, coef[PLAZER_N_COEF];
	uint32_t frame_count, cycles, stall_cycles;
	uint32_t win_x[PLAZER_WINDOWS], win_y[PLAZER_WINDOWS], win_axis[PLAZER_WINDOWS];
	int busy;

	/* frame state */
	uint32_t expect_words, received_words, consumed_words, fifo_level, done_in;
	uint8_t bytes[RM_MAX_BYTES];
	uint16_t cols[PLAZER_WINDOWS][PLAZER_MAX_WIDTH + 1], rows[PLAZER_WINDOWS][PLAZER_MAX_HEIGHT + 1];

	/* statistics for assertions */
	uint64_t reads, writes, ticks, waits, overflow_writes, unmapped_accesses, irq_acks;
	uint32_t last_events;
	const struct plazer_io *io; /* for the ISR emulation */

	/* a camera build (rm_init_camera): the CAMERA_* and SCCB_* registers are storage */
	int camera;
	int sccb_nack;               /* knob: the sensor does not answer */
	uint32_t sccb_ticks;         /* knob: ticks an SCCB access stays BUSY (0: it never finishes) */
	uint32_t commit_after_reads; /* knob: a camera frame commits after this many results reads */
	uint32_t camera_ctrl, camera_status, camera_size, camera_period, camera_frames, camera_dropped;
	uint32_t sccb_device, sccb_cmd, sccb_status, sccb_left, sccb_gos;
	uint32_t results_reads;
	uint8_t sensor[256];         /* the sensor's registers, by the low byte of their address */
};

void rm_init(struct regmodel *m);      /* a healthy device of the header's build, FIFO 512 */
void rm_soft_reset(struct regmodel *m);
uint32_t rm_read32(void *ctx, uint32_t addr);
void rm_write32(void *ctx, uint32_t addr, uint32_t value);
void rm_tick(struct regmodel *m);
int rm_wait(void *ctx, uint32_t max_us, uint32_t *waited_us, uint32_t *events);
struct plazer_io rm_io(struct regmodel *m);
/* what the model commits for a frame (so tests can predict it) */
uint16_t rm_expected_col(const struct regmodel *m, uint32_t window, uint32_t i);
uint16_t rm_expected_row(const struct regmodel *m, uint32_t window, uint32_t i);
/* a camera build with a packet output; no background store */
void rm_init_camera(struct regmodel *m);
/* the sensor delivers a frame: committed with the configuration when the camera is the source */
void rm_camera_frame(struct regmodel *m);
uint32_t rm_caps(uint32_t w, uint32_t h);
uint32_t rm_pipe_caps(uint32_t taps, uint32_t windows, uint32_t frac_bits);

#endif
