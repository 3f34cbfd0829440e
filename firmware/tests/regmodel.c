// SPDX-License-Identifier: MIT
/* Register-window model of the PLazeR SoC: see regmodel.h. */
#include "regmodel.h"

#include <string.h>

#include "plazer_regs.h"

#define ALL_ERRORS PLAZER_ERRORS_W1C_MASK
#define LOCKED_CTRL (PLAZER_CTRL_WEIGHT_MODE_MASK | PLAZER_CTRL_SEGMENT_MODE_MASK)

uint32_t rm_caps(uint32_t w, uint32_t h)
{
	return plazer_caps_max_height_replace(plazer_caps_max_width_replace(0u, w), h);
}

uint32_t rm_pipe_caps(uint32_t taps, uint32_t windows, uint32_t frac_bits)
{
	return plazer_pipe_caps_pos_frac_bits_replace(
		plazer_pipe_caps_windows_replace(plazer_pipe_caps_taps_replace(0u, taps), windows), frac_bits);
}

/* window n's X, Y or AXIS register (and its fields' mask), or NULL */
static uint32_t *rm_window_reg(struct regmodel *m, uint32_t addr, uint32_t *mask)
{
	uint32_t n, k;

	if (addr < PLAZER_WIN_X_ADDR(0) || addr >= PLAZER_WIN_X_ADDR(PLAZER_WINDOWS) || addr % 4)
		return NULL;
	n = (addr - PLAZER_WIN_X_ADDR(0)) / PLAZER_WINDOW_STRIDE;
	k = (addr - PLAZER_WIN_X_ADDR(n)) / 4;
	if (k == 0) {
		*mask = PLAZER_WIN0_X_FIELDS_MASK;
		return &m->win_x[n];
	}
	if (k == 1) {
		*mask = PLAZER_WIN0_Y_FIELDS_MASK;
		return &m->win_y[n];
	}
	if (k == 2) {
		*mask = PLAZER_WIN0_AXIS_FIELDS_MASK;
		return &m->win_axis[n];
	}
	return NULL;
}

/* a register of a window the build lacks: reads 0, refuses writes */
static int rm_absent_window(uint32_t addr)
{
	return addr >= PLAZER_WIN_X_ADDR(PLAZER_WINDOWS) && addr < PLAZER_WIN_X_ADDR(PLAZER_MAX_WINDOWS) &&
	       addr % 4 == 0 && (addr - PLAZER_WINDOW_BASE) % PLAZER_WINDOW_STRIDE < 12u;
}

void rm_soft_reset(struct regmodel *m)
{
	m->ctrl = PLAZER_CTRL_RESET;
	m->status_done = 0;
	m->errors = 0;
	m->pipe_errors = 0;
	m->width = 0;
	m->height = 0;
	m->threshold = PLAZER_THRESHOLD_RESET;
	m->min_weight = PLAZER_MIN_WEIGHT_RESET;
	m->channel_weights = PLAZER_CHANNEL_WEIGHTS_RESET;
	m->coef_shift = PLAZER_COEF_SHIFT_RESET;
	memset(m->coef, 0, sizeof(m->coef));
	m->coef[0] = PLAZER_COEF0_RESET;
	memset(m->win_x, 0, sizeof(m->win_x));
	memset(m->win_y, 0, sizeof(m->win_y));
	memset(m->win_axis, 0, sizeof(m->win_axis));
	m->win_x[0] = PLAZER_WIN0_X_RESET;
	m->win_y[0] = PLAZER_WIN0_Y_RESET;
	m->win_axis[0] = PLAZER_WIN0_AXIS_RESET;
	m->frame_count = 0;
	m->cycles = 0;
	m->stall_cycles = 0;
	m->busy = 0;
	m->expect_words = m->received_words = m->consumed_words = m->fifo_level = m->done_in = 0;
	m->camera_ctrl = m->camera ? plazer_camera_ctrl_laser_replace(0u, PLAZER_CAMERA_CTRL_LASER_ON) : 0u;
	m->camera_status = 0;
	m->sccb_device = m->sccb_cmd = m->sccb_status = m->sccb_left = 0;
}

static void rm_commit(struct regmodel *m);

/* CAMERA_CTRL..SCCB_STATUS: storage in a camera build, else registers that read 0 and refuse writes */
static int rm_camera_reg(uint32_t addr)
{
	return addr >= PLAZER_CAMERA_CTRL_ADDR && addr <= PLAZER_SCCB_STATUS_ADDR && addr % 4 == 0;
}

void rm_init_camera(struct regmodel *m)
{
	rm_init(m);
	m->camera = 1;
	m->pipe_caps |= PLAZER_PIPE_CAPS_CAMERA_MASK | PLAZER_PIPE_CAPS_PACKETS_MASK;
	m->camera_ctrl = plazer_camera_ctrl_laser_replace(0u, PLAZER_CAMERA_CTRL_LASER_ON);
	m->sccb_ticks = 5;
}

static int rm_camera_source(const struct regmodel *m)
{
	return m->camera && plazer_camera_ctrl_source_extract(m->camera_ctrl) ==
			    PLAZER_CAMERA_CTRL_SOURCE_CAMERA;
}

void rm_camera_frame(struct regmodel *m)
{
	size_t i, n = (size_t)m->width * m->height * 3u;

	if (!rm_camera_source(m)) {
		m->camera_dropped++;
		return;
	}
	for (i = 0; i < n && i < sizeof(m->bytes); i++)
		m->bytes[i] = (uint8_t)(i * 7u + (size_t)m->camera_frames * 31u);
	m->camera_frames++;
	rm_commit(m);
}

static void rm_sccb_tick(struct regmodel *m)
{
	uint32_t reg = plazer_sccb_cmd_reg_extract(m->sccb_cmd) & 0xffu;

	if (!m->sccb_left || --m->sccb_left)
		return;
	m->sccb_status = m->sccb_nack ? PLAZER_SCCB_STATUS_NACK_MASK : 0u;
	if (m->sccb_nack)
		return;
	if (plazer_sccb_cmd_op_extract(m->sccb_cmd) == PLAZER_SCCB_CMD_OP_WRITE)
		m->sensor[reg] = (uint8_t)plazer_sccb_cmd_data_extract(m->sccb_cmd);
	else
		m->sccb_status = plazer_sccb_status_data_replace(0u, m->sensor[reg]);
}

/* a write to a camera build's CAMERA_* / SCCB_* register, with the bank's refusals */
static void rm_camera_write(struct regmodel *m, uint32_t addr, uint32_t value)
{
	uint32_t fmt = plazer_camera_ctrl_format_extract(value);

	switch (addr) {
	case PLAZER_CAMERA_CTRL_ADDR:
		if ((value & ~PLAZER_CAMERA_CTRL_FIELDS_MASK) || fmt > PLAZER_CAMERA_CTRL_FORMAT_RAW8_RED ||
		    plazer_camera_ctrl_laser_extract(value) > PLAZER_CAMERA_CTRL_LASER_ALTERNATE ||
		    (plazer_camera_ctrl_stream_extract(value) &&
		     !plazer_pipe_caps_packets_extract(m->pipe_caps))) {
			m->errors |= PLAZER_ERRORS_BAD_VALUE_MASK;
			return;
		}
		if (m->busy && ((value ^ m->camera_ctrl) & PLAZER_CAMERA_CTRL_SOURCE_MASK)) {
			m->errors |= PLAZER_ERRORS_BUSY_WRITE_MASK;
			return;
		}
		m->camera_ctrl = value;
		return;
	case PLAZER_SCCB_DEVICE_ADDR:
		if (value & ~PLAZER_SCCB_DEVICE_FIELDS_MASK)
			m->errors |= PLAZER_ERRORS_BAD_VALUE_MASK;
		else
			m->sccb_device = value;
		return;
	case PLAZER_SCCB_CMD_ADDR:
		if (value & ~PLAZER_SCCB_CMD_FIELDS_MASK) {
			m->errors |= PLAZER_ERRORS_BAD_VALUE_MASK;
			return;
		}
		m->sccb_cmd = value & ~PLAZER_SCCB_CMD_GO_MASK;
		if ((value & PLAZER_SCCB_CMD_GO_MASK) && !(m->sccb_status & PLAZER_SCCB_STATUS_BUSY_MASK)) {
			m->sccb_gos++;
			m->sccb_status = PLAZER_SCCB_STATUS_BUSY_MASK;
			m->sccb_left = m->sccb_ticks;
		}
		return;
	default:
		return; /* RO: ignored */
	}
}

static uint32_t rm_camera_read(const struct regmodel *m, uint32_t addr)
{
	if (!m->camera)
		return 0;
	switch (addr) {
	case PLAZER_CAMERA_CTRL_ADDR: return m->camera_ctrl;
	case PLAZER_CAMERA_STATUS_ADDR: return m->camera_status;
	case PLAZER_CAMERA_SIZE_ADDR: return m->camera_size;
	case PLAZER_CAMERA_PERIOD_ADDR: return m->camera_period;
	case PLAZER_CAMERA_FRAMES_ADDR: return m->camera_frames;
	case PLAZER_CAMERA_DROPPED_ADDR: return m->camera_dropped;
	case PLAZER_SCCB_DEVICE_ADDR: return m->sccb_device;
	case PLAZER_SCCB_CMD_ADDR: return m->sccb_cmd;
	default: return m->sccb_status;
	}
}

void rm_init(struct regmodel *m)
{
	memset(m, 0, sizeof(*m));
	m->id = PLAZER_ID_MAGIC;
	m->version = PLAZER_VERSION_RESET;
	m->caps = rm_caps(PLAZER_MAX_WIDTH, PLAZER_MAX_HEIGHT);
	m->pipe_caps = rm_pipe_caps(PLAZER_TAPS, PLAZER_WINDOWS, PLAZER_POS_FRAC_BITS);
	m->fifo_depth = PLAZER_FIFO_DEPTH;
	m->drain_per_tick = 64;
	m->done_delay_ticks = 2;
	rm_soft_reset(m);
}

uint16_t rm_expected_col(const struct regmodel *m, uint32_t window, uint32_t i)
{
	/* a function of the received pixel bytes of column i (first row), the window and the frame number */
	uint32_t k = 3u * i;

	return (uint16_t)((m->bytes[k] | (uint32_t)m->bytes[k + 1] << 8) ^ (m->frame_count * 7u) ^ i ^
			  (window << 12));
}

uint16_t rm_expected_row(const struct regmodel *m, uint32_t window, uint32_t i)
{
	uint32_t k = 3u * i * m->width;

	return (uint16_t)((m->bytes[k + 2] | (uint32_t)i << 8) ^ (m->frame_count * 13u) ^ (window << 13));
}

/* X1 (Y1) of window n as the SoC takes it: 0 is the frame's edge */
static uint32_t rm_x1(const struct regmodel *m, uint32_t n)
{
	uint32_t x1 = plazer_win0_x_x1_extract(m->win_x[n]);

	return x1 ? x1 : m->width;
}

static uint32_t rm_y1(const struct regmodel *m, uint32_t n)
{
	uint32_t y1 = plazer_win0_y_y1_extract(m->win_y[n]);

	return y1 ? y1 : m->height;
}

/* The pipeline's bad_config rule: at least one window on, every one on inside the frame */
static int rm_windows_ok(const struct regmodel *m)
{
	uint32_t n, x0, x1, y0, y1, on = 0;

	for (n = 0; n < PLAZER_WINDOWS; n++) {
		if (!m->win_axis[n])
			continue;
		on++;
		x0 = plazer_win0_x_x0_extract(m->win_x[n]);
		x1 = rm_x1(m, n);
		y0 = plazer_win0_y_y0_extract(m->win_y[n]);
		y1 = rm_y1(m, n);
		if (x0 >= x1 || x1 > m->width || y0 >= y1 || y1 > m->height)
			return 0;
	}
	return on > 0;
}

static void rm_commit(struct regmodel *m)
{
	uint32_t n, i;

	m->frame_count++;
	for (n = 0; n < PLAZER_WINDOWS; n++) {
		if (m->win_axis[n] & PLAZER_WIN0_AXIS_AXIS_COLS)
			for (i = plazer_win0_x_x0_extract(m->win_x[n]); i < rm_x1(m, n); i++)
				m->cols[n][i] = rm_expected_col(m, n, i);
		if (m->win_axis[n] & PLAZER_WIN0_AXIS_AXIS_ROWS)
			for (i = plazer_win0_y_y0_extract(m->win_y[n]); i < rm_y1(m, n); i++)
				m->rows[n][i] = rm_expected_row(m, n, i);
	}
	m->status_done = 1;
	m->busy = 0;
}

static int rm_irq_line(const struct regmodel *m)
{
	return (m->ctrl & PLAZER_CTRL_IRQ_EN_MASK) && (m->status_done || m->errors);
}

static uint32_t rm_status(const struct regmodel *m)
{
	return (m->busy ? PLAZER_STATUS_BUSY_MASK : 0) | (m->status_done ? PLAZER_STATUS_DONE_MASK : 0) |
	       (m->errors ? PLAZER_STATUS_ERROR_MASK : 0) | (rm_irq_line(m) ? PLAZER_STATUS_IRQ_MASK : 0);
}

static void rm_abort(struct regmodel *m)
{
	m->busy = 0;
	m->fifo_level = 0;
	m->expect_words = 0;
	m->done_in = 0;
}

void rm_tick(struct regmodel *m)
{
	uint32_t n;

	m->ticks++;
	rm_sccb_tick(m);
	if (!m->busy)
		return;
	m->cycles += 64;
	n = m->fifo_level < m->drain_per_tick ? m->fifo_level : m->drain_per_tick;
	m->fifo_level -= n;
	m->consumed_words += n;
	if (m->inject_error_at && m->consumed_words >= m->inject_error_at && !(m->errors & PLAZER_ERRORS_FRAMING_MASK)) {
		m->errors |= PLAZER_ERRORS_FRAMING_MASK;
		m->pipe_errors |= PLAZER_PIPE_ERRORS_SHORT_LINE_MASK;
		rm_abort(m); /* the pipeline drops a broken frame and emits nothing */
		return;
	}
	if (m->consumed_words == m->expect_words && m->fifo_level == 0 && !m->never_done && !rm_windows_ok(m)) {
		m->errors |= PLAZER_ERRORS_FRAMING_MASK;
		m->pipe_errors |= PLAZER_PIPE_ERRORS_BAD_CONFIG_MASK;
		rm_abort(m); /* a window outside the frame: the pipeline drops the frame */
		return;
	}
	if (m->consumed_words == m->expect_words && m->fifo_level == 0 && !m->never_done) {
		if (m->done_in == 0)
			m->done_in = m->done_delay_ticks + 1;
		if (--m->done_in == 0)
			rm_commit(m);
	}
}

static uint32_t rm_window(const uint16_t *pos, uint32_t word)
{
	return pos[(size_t)2 * word] | (uint32_t)pos[(size_t)2 * word + 1] << 16;
}

uint32_t rm_read32(void *ctx, uint32_t addr)
{
	struct regmodel *m = ctx;
	uint32_t n, base, mask, v, *reg;

	m->reads++;
	for (n = 0; n < PLAZER_WINDOWS && addr % 4 == 0; n++) {
		base = plazer_results_offset(PLAZER_MAX_WIDTH, PLAZER_MAX_HEIGHT, PLAZER_WINDOWS, n, 0);
		if (addr >= base && addr < base + 4u * PLAZER_WIN0_COLS_WORDS) {
			v = rm_window(m->cols[n], (addr - base) / 4);
			goto results;
		}
		base = plazer_results_offset(PLAZER_MAX_WIDTH, PLAZER_MAX_HEIGHT, PLAZER_WINDOWS, n, 1);
		if (addr >= base && addr < base + 4u * PLAZER_WIN0_ROWS_WORDS) {
			v = rm_window(m->rows[n], (addr - base) / 4);
			goto results;
		}
	}
	if (rm_camera_reg(addr))
		return rm_camera_read(m, addr);
	reg = rm_window_reg(m, addr, &mask);
	if (reg)
		return *reg;
	if (rm_absent_window(addr))
		return 0;
	if (addr >= PLAZER_COEF_ADDR(0) && addr < PLAZER_COEF_ADDR(PLAZER_N_COEF) && addr % 4 == 0)
		return m->coef[(addr - PLAZER_COEF_ADDR(0)) / 4];
	switch (addr) {
	case PLAZER_ID_ADDR: return m->id;
	case PLAZER_VERSION_ADDR: return m->version;
	case PLAZER_CAPS_ADDR: return m->caps;
	case PLAZER_PIPE_CAPS_ADDR: return m->pipe_caps;
	case PLAZER_FIFO_DEPTH_ADDR: return m->fifo_depth;
	case PLAZER_CTRL_ADDR: return m->ctrl & ~(PLAZER_CTRL_START_MASK | PLAZER_CTRL_ABORT_MASK |
						PLAZER_CTRL_SOFT_RESET_MASK);
	case PLAZER_STATUS_ADDR: return rm_status(m);
	case PLAZER_ERRORS_ADDR: return m->errors;
	case PLAZER_PIPE_ERRORS_ADDR: return m->pipe_errors;
	case PLAZER_FRAME_WIDTH_ADDR: return m->width;
	case PLAZER_FRAME_HEIGHT_ADDR: return m->height;
	case PLAZER_THRESHOLD_ADDR: return m->threshold;
	case PLAZER_MIN_WEIGHT_ADDR: return m->min_weight;
	case PLAZER_CHANNEL_WEIGHTS_ADDR: return m->channel_weights;
	case PLAZER_COEF_SHIFT_ADDR: return m->coef_shift;
	case PLAZER_FRAME_COUNT_ADDR: return m->frame_count;
	case PLAZER_CYCLES_ADDR: return m->cycles;
	case PLAZER_STALL_CYCLES_ADDR: return m->stall_cycles;
	case PLAZER_FIFO_LEVEL_ADDR: return m->fifo_level;
	case PLAZER_PIXEL_ADDR: return 0;
	default:
		m->unmapped_accesses++;
		m->errors |= PLAZER_ERRORS_UNMAPPED_MASK;
		return PLAZER_UNMAPPED_VALUE;
	}
results:
	/* a camera frame that lands while the driver copies the previous one out */
	if (m->commit_after_reads && ++m->results_reads == m->commit_after_reads) {
		m->commit_after_reads = 0;
		rm_camera_frame(m);
	}
	return v;
}

/* A locked configuration register: ignored (and flagged) when a busy write would change it. */
static void rm_locked(struct regmodel *m, uint32_t *reg, uint32_t value, uint32_t mask)
{
	value &= mask;
	if (m->busy) {
		if (value != *reg)
			m->errors |= PLAZER_ERRORS_BUSY_WRITE_MASK;
		return;
	}
	*reg = value;
}

static void rm_start(struct regmodel *m)
{
	if (m->busy || rm_camera_source(m)) {
		m->errors |= PLAZER_ERRORS_START_BUSY_MASK;
		return;
	}
	if (m->width < 1 || m->width > plazer_caps_max_width_extract(m->caps) || m->height < 1 ||
	    m->height > plazer_caps_max_height_extract(m->caps)) {
		m->errors |= PLAZER_ERRORS_BAD_CONFIG_MASK;
		return;
	}
	m->busy = 1;
	m->status_done = 0;
	m->expect_words = plazer_pixel_words(m->width, m->height);
	m->received_words = m->consumed_words = m->fifo_level = 0;
	m->cycles = 0;
	m->done_in = 0;
	memset(m->bytes, 0, sizeof(m->bytes));
}

static void rm_pixel(struct regmodel *m, uint32_t value)
{
	uint32_t k;

	if (!m->busy || m->received_words >= m->expect_words) {
		m->errors |= PLAZER_ERRORS_PIXEL_IDLE_MASK;
		return;
	}
	if (m->fifo_level >= m->fifo_depth) {
		m->overflow_writes++;
		m->errors |= PLAZER_ERRORS_FIFO_OVERFLOW_MASK;
		rm_abort(m);
		return;
	}
	for (k = 0; k < 4; k++)
		m->bytes[(size_t)4 * m->received_words + k] = (uint8_t)(value >> (8 * k));
	m->received_words++;
	m->fifo_level++;
}

void rm_write32(void *ctx, uint32_t addr, uint32_t value)
{
	struct regmodel *m = ctx;
	uint32_t keep, mask, *reg;

	m->writes++;
	if (m->camera && rm_camera_reg(addr)) { /* the header's build has none: its checks refuse all */
		rm_camera_write(m, addr, value);
		return;
	}
	if (!plazer_write_accepted(addr, value)) { /* a value that does not fit: refused whole, never cut */
		m->errors |= PLAZER_ERRORS_BAD_VALUE_MASK;
		return;
	}
	if (addr >= PLAZER_COEF_ADDR(0) && addr < PLAZER_COEF_ADDR(PLAZER_N_COEF) && addr % 4 == 0) {
		rm_locked(m, &m->coef[(addr - PLAZER_COEF_ADDR(0)) / 4], value, PLAZER_COEF0_VALUE_MASK);
		return;
	}
	reg = rm_window_reg(m, addr, &mask);
	if (reg) {
		rm_locked(m, reg, value, mask);
		return;
	}
	switch (addr) {
	case PLAZER_CTRL_ADDR:
		if (value & PLAZER_CTRL_SOFT_RESET_MASK) {
			rm_soft_reset(m);
			return;
		}
		keep = m->ctrl & LOCKED_CTRL;
		if (m->busy && (value & LOCKED_CTRL) != keep)
			m->errors |= PLAZER_ERRORS_BUSY_WRITE_MASK;
		else
			keep = value & LOCKED_CTRL;
		m->ctrl = keep | (value & PLAZER_CTRL_IRQ_EN_MASK);
		if (value & PLAZER_CTRL_ABORT_MASK)
			rm_abort(m);
		if (value & PLAZER_CTRL_START_MASK)
			rm_start(m);
		return;
	case PLAZER_STATUS_ADDR:
		if (value & PLAZER_STATUS_DONE_MASK)
			m->status_done = 0;
		return;
	case PLAZER_ERRORS_ADDR:
		m->errors &= ~(value & ALL_ERRORS);
		if (value & PLAZER_ERRORS_FRAMING_MASK)
			m->pipe_errors = 0;
		if (value & PLAZER_ERRORS_CAMERA_MASK)
			m->camera_status = 0;
		return;
	case PLAZER_FRAME_WIDTH_ADDR: rm_locked(m, &m->width, value, PLAZER_FRAME_WIDTH_VALUE_MASK); return;
	case PLAZER_FRAME_HEIGHT_ADDR: rm_locked(m, &m->height, value, PLAZER_FRAME_HEIGHT_VALUE_MASK); return;
	case PLAZER_THRESHOLD_ADDR: rm_locked(m, &m->threshold, value, PLAZER_THRESHOLD_VALUE_MASK); return;
	case PLAZER_MIN_WEIGHT_ADDR: rm_locked(m, &m->min_weight, value, PLAZER_MIN_WEIGHT_VALUE_MASK); return;
	case PLAZER_CHANNEL_WEIGHTS_ADDR:
		rm_locked(m, &m->channel_weights, value,
			  PLAZER_CHANNEL_WEIGHTS_R_MASK | PLAZER_CHANNEL_WEIGHTS_G_MASK |
			  PLAZER_CHANNEL_WEIGHTS_B_MASK);
		return;
	case PLAZER_COEF_SHIFT_ADDR: rm_locked(m, &m->coef_shift, value, PLAZER_COEF_SHIFT_VALUE_MASK); return;
	case PLAZER_PIXEL_ADDR: rm_pixel(m, value); return;
	case PLAZER_ID_ADDR: case PLAZER_VERSION_ADDR: case PLAZER_CAPS_ADDR: case PLAZER_PIPE_CAPS_ADDR:
	case PLAZER_FIFO_DEPTH_ADDR:
	case PLAZER_PIPE_ERRORS_ADDR: case PLAZER_FRAME_COUNT_ADDR: case PLAZER_CYCLES_ADDR:
	case PLAZER_STALL_CYCLES_ADDR: case PLAZER_FIFO_LEVEL_ADDR:
		return; /* RO: ignored */
	default:
		m->unmapped_accesses++;
		m->errors |= PLAZER_ERRORS_UNMAPPED_MASK;
		return;
	}
}

int rm_wait(void *ctx, uint32_t max_us, uint32_t *waited_us, uint32_t *events)
{
	struct regmodel *m = ctx;
	uint32_t t = 0;

	m->waits++;
	if (m->wait_ret)
		return m->wait_ret;
	/* one tick = 10 us of device time; a waiter with an interrupt sleeps until the line rises */
	do {
		rm_tick(m);
		t += 10;
		if (m->isr && rm_irq_line(m)) {
			*events = plazer_irq_ack(m->io);
			m->irq_acks++;
			m->last_events = *events;
			break;
		}
	} while (m->isr && t < max_us);
	*waited_us = t;
	return 0;
}

struct plazer_io rm_io(struct regmodel *m)
{
	struct plazer_io io;

	io.read32 = rm_read32;
	io.write32 = rm_write32;
	io.wait = rm_wait;
	io.ctx = m;
	return io;
}
