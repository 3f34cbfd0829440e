/* SPDX-License-Identifier: MIT */
/*
 * Transports of plazer-capture: the kernel module (/dev/plazer ioctls), a UIO device or /dev/mem mapping
 * driven by libplazer in user space, and the compiled Verilator SoC (firmware in the loop, dlopen()ed).
 */
#ifndef PLAZER_TRANSPORT_H
#define PLAZER_TRANSPORT_H

#include <stddef.h>
#include <stdint.h>

#include "libplazer.h"

enum transport_kind { T_IOCTL, T_UIO, T_MEM, T_SIM };

struct sim_api {
	void *(*open)(const char *vcd);
	void (*close)(void *sim);
	uint32_t (*read32)(void *sim, uint32_t addr);
	void (*write32)(void *sim, uint32_t addr, uint32_t value);
	int (*wait_irq)(void *sim, uint64_t max_cycles);
	void (*tick)(void *sim, uint64_t n);
	uint64_t (*cycles)(const void *sim);
};

struct transport {
	enum transport_kind kind;
	int fd;
	volatile uint32_t *map;
	size_t map_len;
	void *dl;
	void *sim;
	struct sim_api api;
	double sim_mhz;        /* simulated clock: turns the core's microseconds into cycles */
	struct plazer_dev dev; /* libplazer state for the user-space transports */
	struct plazer_info info;
	int have_cfg;
	struct plazer_config cfg;
};

struct frame_stats {
	uint32_t frame_count;
	uint32_t cycles;
	uint64_t sim_cycles; /* total simulated clocks of the frame, bus traffic included (sim only) */
};

/*
 * spec: "/dev/plazer" (or any path not matching the others: the ioctl interface), "/dev/uioN",
 * "mem:0xADDR" (physical base, e.g. mem:0xFF200000 on the DE1-SoC lightweight bridge),
 * "sim:/path/libplazer_sim.so".  Returns 0 or fills err.
 */
int transport_open(struct transport *t, const char *spec, char *err, size_t errlen);
int transport_configure(struct transport *t, const struct plazer_config *cfg, char *err, size_t errlen);
/* 0, or a negative libplazer error / -errno from the kernel (err filled either way). */
int transport_process(struct transport *t, const uint8_t *rgb, uint16_t *cols, uint16_t *rows,
		      uint32_t timeout_ms, struct frame_stats *st, char *err, size_t errlen);
void transport_close(struct transport *t);

#endif
