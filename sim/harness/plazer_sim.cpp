// SPDX-License-Identifier: MIT
// Verilator harness of the PLazeR SoC: a Wishbone B4 classic master behind the C API of plazer_sim.h.
// Per clock: inputs set, eval with clk low (combinational settle, sample ack/err/dat_r), eval with clk high.
#include "plazer_sim.h"

#include <memory>

#include "Vplazer_soc.h"
#include "verilated.h"
#ifdef PLAZER_TRACE
#include "verilated_vcd_c.h"
#endif

// The register window and the value an unmapped read returns come from plazer.regmap (compiler -D flags).
#ifndef PLAZER_SIM_WINDOW_BYTES
#error "build through plazer.sim.verilator_soc: it passes PLAZER_SIM_WINDOW_BYTES and PLAZER_SIM_UNMAPPED"
#endif

namespace {
constexpr int kMaxWait = 64;  // clocks one access may take before the harness calls it a hang
constexpr uint32_t kWindow = PLAZER_SIM_WINDOW_BYTES;
constexpr uint32_t kUnmapped = PLAZER_SIM_UNMAPPED;
}

struct plazer_sim {
    std::unique_ptr<VerilatedContext> ctx;
    std::unique_ptr<Vplazer_soc> top;
    uint64_t cycles = 0;  // since open (reset cycles excluded)
    uint64_t clocks = 0;  // every clock, for the waveform's time axis
    int last_err = 0;
#ifdef PLAZER_TRACE
    std::unique_ptr<VerilatedVcdC> vcd;
    uint64_t last_dump = 0;
    bool dumped = false;
#endif
};

#ifdef PLAZER_TRACE
// 10 time units per clock: low half at 10n, rising edge at 10n+5; a second settle within one clock is not
// dumped again (VCD time must increase).
static inline void dump(plazer_sim *s, uint64_t t) {
    if (s->vcd && (!s->dumped || t > s->last_dump)) {
        s->vcd->dump(t);
        s->last_dump = t;
        s->dumped = true;
    }
}
#endif

static inline void settle(plazer_sim *s) {
    s->top->clk = 0;
    s->top->eval();
#ifdef PLAZER_TRACE
    dump(s, s->clocks * 10);
#endif
}

static inline void rise(plazer_sim *s) {
    s->top->clk = 1;
    s->top->eval();
#ifdef PLAZER_TRACE
    dump(s, s->clocks * 10 + 5);
#endif
    s->cycles++;
    s->clocks++;
}

static inline void bus_idle(plazer_sim *s) {
    s->top->wb_cyc = 0;
    s->top->wb_stb = 0;
    s->top->wb_we = 0;
}

static inline void bus_request(plazer_sim *s, uint32_t addr, int we, uint32_t data) {
    s->top->wb_cyc = 1;
    s->top->wb_stb = 1;
    s->top->wb_we = we;
    s->top->wb_sel = 0xF;
    s->top->wb_adr = addr >> 2;
    s->top->wb_dat_w = data;
}

// An address beyond the SoC's window is answered with err and the unmapped value without a bus cycle, as the
// bridges' adapter does: the SoC decodes only the window's address bits and would alias it onto a register.
static inline bool outside(plazer_sim *s, uint32_t addr) {
    if (addr < kWindow) return false;
    s->last_err = 1;
    return true;
}

// Clock until the current request terminates; returns the read data sampled with the termination.
static inline uint32_t bus_finish(plazer_sim *s) {
    for (int i = 0; i < kMaxWait; i++) {
        settle(s);
        const int ack = s->top->wb_ack, err = s->top->wb_err;
        const uint32_t data = s->top->wb_dat_r;
        rise(s);
        if (ack || err) {
            s->last_err = err ? 1 : 0;
            return data;
        }
    }
    s->last_err = -1;
    return 0xFFFFFFFFu;
}

extern "C" {

plazer_sim *plazer_sim_open(const char *vcd_path) {
    auto *s = new plazer_sim;
    s->ctx = std::make_unique<VerilatedContext>();
    s->top = std::make_unique<Vplazer_soc>(s->ctx.get());
#ifdef PLAZER_TRACE
    if (vcd_path) {
        s->ctx->traceEverOn(true);
        s->vcd = std::make_unique<VerilatedVcdC>();
        s->top->trace(s->vcd.get(), 99);
        s->vcd->open(vcd_path);
    }
#else
    (void)vcd_path;
#endif
    bus_idle(s);
    s->top->rst = 1;
    for (int i = 0; i < 4; i++) {
        settle(s);
        rise(s);
    }
    s->top->rst = 0;
    s->cycles = 0;
    return s;
}

void plazer_sim_close(plazer_sim *s) {
    if (!s) return;
#ifdef PLAZER_TRACE
    if (s->vcd) s->vcd->close();
#endif
    s->top->final();
    delete s;
}

uint32_t plazer_sim_read32(void *sim, uint32_t addr) {
    auto *s = static_cast<plazer_sim *>(sim);
    if (outside(s, addr)) return kUnmapped;
    bus_request(s, addr, 0, 0);
    const uint32_t v = bus_finish(s);
    bus_idle(s);
    return v;
}

void plazer_sim_write32(void *sim, uint32_t addr, uint32_t value) {
    auto *s = static_cast<plazer_sim *>(sim);
    if (outside(s, addr)) return;
    bus_request(s, addr, 1, value);
    bus_finish(s);
    bus_idle(s);
}

int plazer_sim_last_err(const plazer_sim *s) { return s->last_err; }

void plazer_sim_write_burst(plazer_sim *s, uint32_t addr, const uint32_t *words, size_t n) {
    if (outside(s, addr)) return;
    for (size_t i = 0; i < n; i++) {
        bus_request(s, addr, 1, words[i]);
        bus_finish(s);
    }
    bus_idle(s);
}

void plazer_sim_read_block(plazer_sim *s, uint32_t addr, uint32_t *out, size_t n) {
    for (size_t i = 0; i < n; i++) {
        const uint32_t a = addr + 4u * static_cast<uint32_t>(i);
        if (outside(s, a)) {
            out[i] = kUnmapped;
            continue;
        }
        bus_request(s, a, 0, 0);
        out[i] = bus_finish(s);
    }
    bus_idle(s);
}

size_t plazer_sim_push_fifo(plazer_sim *s, uint32_t data_addr, uint32_t level_addr, uint32_t depth,
                            const uint32_t *words, size_t n, uint64_t max_wait_cycles, uint64_t *polls,
                            uint32_t *last_level) {
    size_t i = 0;
    uint64_t since = s->cycles;  // clock of the last progress
    while (i < n) {
        const uint32_t level = plazer_sim_read32(s, level_addr);
        if (polls) (*polls)++;
        if (last_level) *last_level = level;
        if (level >= depth) {
            if (s->cycles - since > max_wait_cycles) break;
            continue;
        }
        size_t k = depth - level;
        if (k > n - i) k = n - i;
        plazer_sim_write_burst(s, data_addr, words + i, k);
        i += k;
        since = s->cycles;
    }
    return i;
}

int plazer_sim_irq(plazer_sim *s) {
    settle(s);
    return s->top->irq ? 1 : 0;
}

int plazer_sim_wait_irq(plazer_sim *s, uint64_t max_cycles) {
    bus_idle(s);
    for (uint64_t i = 0; i < max_cycles; i++) {
        settle(s);
        if (s->top->irq) return 1;
        rise(s);
    }
    settle(s);
    return s->top->irq ? 1 : 0;
}

void plazer_sim_tick(plazer_sim *s, uint64_t n) {
    bus_idle(s);
    for (uint64_t i = 0; i < n; i++) {
        settle(s);
        rise(s);
    }
}

uint64_t plazer_sim_cycles(const plazer_sim *s) { return s->cycles; }

}  // extern "C"
