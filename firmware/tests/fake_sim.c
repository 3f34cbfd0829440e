// SPDX-License-Identifier: MIT
/*
 * The register-window model behind the plazer_sim C API of sim/harness/plazer_sim.h, built as a shared
 * library: lets the tests drive plazer-capture's "sim:" transport (dlopen, symbol lookup, IRQ wait, CSV
 * output, exit codes) without the Verilator build.  Positions are regmodel's byte pattern, not the
 * pipeline's; the real SoC is the firmware-in-the-loop test.  PLAZER_FAKE_NEVER_DONE=1 makes every frame
 * hang, PLAZER_FAKE_BAD_ID=1 makes probe fail.
 */
#include <stdint.h>
#include <stdlib.h>

#include "plazer_regs.h"
#include "regmodel.h"

struct fake {
	struct regmodel m;
	struct plazer_io io;
};

void *plazer_sim_open(const char *vcd);
void plazer_sim_close(void *sim);
uint32_t plazer_sim_read32(void *sim, uint32_t addr);
void plazer_sim_write32(void *sim, uint32_t addr, uint32_t value);
int plazer_sim_wait_irq(void *sim, uint64_t max_cycles);
void plazer_sim_tick(void *sim, uint64_t n);
uint64_t plazer_sim_cycles(const void *sim);

void *plazer_sim_open(const char *vcd)
{
	struct fake *f = calloc(1, sizeof(*f));

	(void)vcd;
	if (!f)
		return NULL;
	rm_init(&f->m);
	f->io = rm_io(&f->m);
	f->m.io = &f->io;
	if (getenv("PLAZER_FAKE_NEVER_DONE"))
		f->m.never_done = 1;
	if (getenv("PLAZER_FAKE_BAD_ID"))
		f->m.id = 0;
	return f;
}

void plazer_sim_close(void *sim)
{
	free(sim);
}

uint32_t plazer_sim_read32(void *sim, uint32_t addr)
{
	return rm_read32(&((struct fake *)sim)->m, addr);
}

void plazer_sim_write32(void *sim, uint32_t addr, uint32_t value)
{
	rm_write32(&((struct fake *)sim)->m, addr, value);
}

/* one model tick = 10 us = 1500 clocks at 150 MHz */
int plazer_sim_wait_irq(void *sim, uint64_t max_cycles)
{
	struct fake *f = sim;
	uint64_t c;

	for (c = 0; c < max_cycles; c += 1500) {
		rm_tick(&f->m);
		if (rm_read32(&f->m, PLAZER_STATUS_ADDR) & PLAZER_STATUS_IRQ_MASK)
			return 1;
	}
	return 0;
}

void plazer_sim_tick(void *sim, uint64_t n)
{
	struct fake *f = sim;
	uint64_t c;

	for (c = 0; c < n; c += 1500)
		rm_tick(&f->m);
}

uint64_t plazer_sim_cycles(const void *sim)
{
	return ((const struct fake *)sim)->m.ticks * 1500u;
}
