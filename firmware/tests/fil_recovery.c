// SPDX-License-Identifier: MIT
/*
 * Firmware in the loop, error paths: the driver core against the compiled Verilator SoC (sim: transport
 * of plazer-capture), through aborts, a timeout, an incomplete frame, a soft reset, a START the device
 * refuses, a stale unmapped-access flag, and the polling (no interrupt) wait.  After each one a full frame
 * must come out right; the positions are printed ("R<n> col|row i pos") for tests/test_firmware_fil.py to
 * compare with plazer.model.  Usage: fil_recovery LIB FRAME.raw (640x480 RGB888).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "libplazer.h"
#include "plazer_regs.h"
#include "transport.h"

#define W 640u
#define H 480u

static uint8_t frame[W * H * 3];
static uint16_t cols[W], rows[H];
static int failures;

static void expect(int got, int want, const char *what)
{
	printf("%s %s: %s (want %s)\n", got == want ? "ok" : "FAIL", what, plazer_strerror(got),
	       plazer_strerror(want));
	if (got != want)
		failures++;
}

static void good_frame(struct plazer_dev *dev, int n)
{
	uint32_t i;
	int e = plazer_process_frame(dev, frame, sizeof(frame), 1000000);

	expect(e, PLAZER_OK, "full frame");
	e = plazer_read_results(dev, cols, W, rows, H);
	expect(e, PLAZER_OK, "read results");
	for (i = 0; i < W; i++)
		printf("R%d col %u %u\n", n, (unsigned int)i, (unsigned int)cols[i]);
	for (i = 0; i < H; i++)
		printf("R%d row %u %u\n", n, (unsigned int)i, (unsigned int)rows[i]);
}

int main(int argc, char **argv)
{
	struct transport t;
	struct plazer_config cfg;
	struct plazer_dev *dev;
	struct plazer_status st;
	char spec[1024], err[512];
	uint32_t errors = 0;
	FILE *f;

	if (argc != 3)
		return 2;
	f = fopen(argv[2], "rb");
	if (!f || fread(frame, 1, sizeof(frame), f) != sizeof(frame))
		return 2;
	fclose(f);
	snprintf(spec, sizeof(spec), "sim:%s", argv[1]);
	if (transport_open(&t, spec, err, sizeof(err))) {
		fprintf(stderr, "%s\n", err);
		return 3;
	}
	dev = &t.dev;
	plazer_config_default(&cfg, W, H);
	cfg.threshold = 80;
	expect(plazer_configure(dev, &cfg), PLAZER_OK, "configure");
	good_frame(dev, 0);

	/* abort half way through a frame, then a whole frame */
	expect(plazer_frame_begin(dev), PLAZER_OK, "begin");
	expect(plazer_push_pixels(dev, frame, W * H / 2), PLAZER_OK, "push half a frame");
	expect(plazer_abort(dev), PLAZER_OK, "abort mid-frame");
	plazer_read_status(dev, &st);
	expect((st.status & PLAZER_STATUS_BUSY_MASK) ? PLAZER_E_BUSY : PLAZER_OK, PLAZER_OK, "idle after abort");
	good_frame(dev, 1);

	/* end a frame that is short of pixels: refused by the core, aborted, then a whole frame */
	expect(plazer_frame_begin(dev), PLAZER_OK, "begin");
	expect(plazer_push_pixels(dev, frame, 1000), PLAZER_OK, "push 1000 pixels");
	expect(plazer_frame_end(dev, 1000), PLAZER_E_STATE, "end an incomplete frame");
	expect(plazer_abort(dev), PLAZER_OK, "abort");
	good_frame(dev, 2);

	/*
	 * The timeout covers the wait after the last pixel (the pipeline works while pixels arrive), so 1 us
	 * is far below the several lines of latency left then: process_frame aborts the frame.
	 */
	expect(plazer_process_frame(dev, frame, sizeof(frame), 1), PLAZER_E_TIMEOUT, "1 us timeout");
	good_frame(dev, 3);

	/* soft reset: everything back to reset values, so configure again */
	expect(plazer_soft_reset(dev), PLAZER_OK, "soft reset");
	expect(plazer_frame_begin(dev), PLAZER_E_STATE, "begin without configuration after reset");
	expect(plazer_configure(dev, &cfg), PLAZER_OK, "configure after reset");
	good_frame(dev, 4);

	/* the device itself refuses START (width 0 written behind the core's back) */
	dev->io.write32(dev->io.ctx, PLAZER_FRAME_WIDTH_ADDR, 0);
	expect(plazer_frame_begin(dev), PLAZER_E_HW, "START refused by the device (BAD_CONFIG)");
	plazer_read_errors(dev, &errors);
	expect((errors & PLAZER_ERRORS_BAD_CONFIG_MASK) ? PLAZER_OK : PLAZER_E_HW, PLAZER_OK, "BAD_CONFIG flagged");
	expect(plazer_configure(dev, &cfg), PLAZER_OK, "configure again");
	good_frame(dev, 5);

	/* a stale error from an unmapped access does not fail the next frame */
	if (dev->io.read32(dev->io.ctx, PLAZER_CSR_BYTES - 4u) != PLAZER_UNMAPPED_VALUE)
		expect(PLAZER_E_HW, PLAZER_OK, "unmapped read returns the defined value");
	plazer_read_errors(dev, &errors);
	expect((errors & PLAZER_ERRORS_UNMAPPED_MASK) ? PLAZER_OK : PLAZER_E_HW, PLAZER_OK, "UNMAPPED flagged");
	good_frame(dev, 6);

	/* polling instead of the interrupt */
	expect(plazer_set_irq(dev, 0), PLAZER_OK, "interrupt off");
	good_frame(dev, 7);

	transport_close(&t);
	printf("fil_recovery: %d failures\n", failures);
	return failures ? 1 : 0;
}
