/* SPDX-License-Identifier: MIT */
/*
 * plazer_sim: the compiled (Verilator) PLazeR SoC with a C bus-master API.
 *
 * The harness is a Wishbone B4 classic master on the SoC's one bus port (docs/architecture.md): request
 * signals are set, ack/err are sampled before the rising edge, the access ends at that edge. Addresses are
 * byte addresses from firmware/include/plazer_regs.h.
 *
 * plazer_sim_read32/plazer_sim_write32 take the simulation as a void * first argument so they plug straight
 * into libplazer's struct plazer_io { read32, write32, wait, ctx } (firmware in the loop). Build with
 * `python -m plazer.sim.verilator_soc --print-build` which prints the include dir and the library to link.
 * Not thread-safe: one simulation per thread.
 */
#ifndef PLAZER_SIM_H
#define PLAZER_SIM_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

typedef struct plazer_sim plazer_sim;

/* New simulation, reset applied and released. vcd_path: VCD file to write (NULL: none; needs a trace build). */
plazer_sim *plazer_sim_open(const char *vcd_path);
void plazer_sim_close(plazer_sim *sim);

/*
 * One 32-bit access (sel = 0xF). An address at or beyond the SoC's register window (PLAZER_ADDR_BYTES) ends
 * with err and reads PLAZER_UNMAPPED_VALUE without a bus cycle: it never aliases onto a register.
 */
uint32_t plazer_sim_read32(void *sim, uint32_t addr);
void plazer_sim_write32(void *sim, uint32_t addr, uint32_t value);
/* Termination of the last access: 0 ack, 1 err (unmapped address), -1 no answer within 64 clocks (a hang). */
int plazer_sim_last_err(const plazer_sim *sim);

/* n back-to-back writes to one address (a FIFO port) with stb held high: one clock per word. */
void plazer_sim_write_burst(plazer_sim *sim, uint32_t addr, const uint32_t *words, size_t n);
/* n reads of consecutive words from addr into out. */
void plazer_sim_read_block(plazer_sim *sim, uint32_t addr, uint32_t *out, size_t n);
/*
 * The firmware's paced FIFO push: repeat { free = depth - read32(level_addr); write_burst(min(free, left)) }.
 * Gives up when max_wait_cycles pass without progress. Returns the words pushed (n unless it gave up); adds
 * the level reads made to *polls and leaves the last level read in *last_level (either may be NULL).
 */
size_t plazer_sim_push_fifo(plazer_sim *sim, uint32_t data_addr, uint32_t level_addr, uint32_t depth,
			    const uint32_t *words, size_t n, uint64_t max_wait_cycles, uint64_t *polls,
			    uint32_t *last_level);

/* Run idle clocks until the IRQ line is high or max_cycles passed: 1 if it fired, 0 on timeout. */
int plazer_sim_wait_irq(plazer_sim *sim, uint64_t max_cycles);
int plazer_sim_irq(plazer_sim *sim);
/* n idle clocks. */
void plazer_sim_tick(plazer_sim *sim, uint64_t n);
/* Clocks since open. */
uint64_t plazer_sim_cycles(const plazer_sim *sim);

#ifdef PLAZER_SIM_CAMERA
/*
 * A camera build (built with PLAZER_SIM_CAMERA): the sensor's pins, its SCCB and the packet output.
 * Pipeline clock and PCLK are two unrelated clocks with periods in picoseconds; the SoC's reset is held for
 * several of both.
 */
plazer_sim *plazer_sim_open_camera(const char *vcd_path, uint64_t clk_ps, uint64_t pclk_ps);
/* The sensor's SCCB side: called with the wire levels whenever the master moves one; returns 1 while the
 * sensor pulls SDA low. */
typedef int (*plazer_sim_sccb_fn)(void *ctx, int scl, int sda);
void plazer_sim_camera_sccb(plazer_sim *sim, plazer_sim_sccb_fn fn, void *ctx);
/* Queue n PCLKs of pins after those queued before (the pins idle low once all are played). */
void plazer_sim_camera_show(plazer_sim *sim, const uint8_t *vsync, const uint8_t *href, const uint8_t *data,
			    size_t n);
/* PCLKs queued and not yet played. */
uint64_t plazer_sim_camera_pending(const plazer_sim *sim);
/* Run idle bus clocks until every queued PCLK has been played. */
void plazer_sim_camera_play(plazer_sim *sim);
/* Take up to max packet bytes the SoC has sent (oldest first); returns how many. */
size_t plazer_sim_camera_packets(plazer_sim *sim, uint8_t *buf, size_t max);
/* Take up to max laser levels, one per frame, as the pin was at the frame's first HREF. */
size_t plazer_sim_camera_lit(plazer_sim *sim, uint8_t *buf, size_t max);
/* The packet output's ready (0: a link that takes nothing). */
void plazer_sim_camera_link(plazer_sim *sim, int ready);
/* PCLK rising edges since open. */
uint64_t plazer_sim_camera_pclks(const plazer_sim *sim);
#endif

#ifdef __cplusplus
}
#endif

#endif /* PLAZER_SIM_H */
