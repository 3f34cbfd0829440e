// SPDX-License-Identifier: MIT
// Verilator harness of the PLazeR SoC: a Wishbone B4 classic master behind the C API of plazer_sim.h.
// Per clock: inputs set, eval with clk low (combinational settle, sample ack/err/dat_r), eval with clk high.
#include "plazer_sim.h"

#include <cstring>
#include <memory>
#include <vector>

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

#ifdef PLAZER_SIM_CAMERA
// The sensor's side of a camera build.  Time runs in picoseconds: pipeline clock n rises at (n + 1) * clk_ps
// and falls half a period before; PCLK toggles every pclk_ps / 2 on its own.  The pins change on PCLK's
// falling edge and are sampled on its rising one (both sensors' datasheets), one queued entry per PCLK.
struct camera_side {
    uint64_t clk_ps = 6667, pclk_half = 3333, next_pclk = 3333;
    uint64_t pclks = 0;
    std::vector<uint8_t> pins, data;  // per PCLK: bit 0 VSYNC, bit 1 HREF; the data byte
    size_t at = 0;                    // the next entry to put on the pins
    bool in_frame = false;            // an HREF seen since the last VSYNC
    std::vector<uint8_t> lit;         // the laser pin at each frame's first HREF
    std::vector<uint8_t> packets;     // bytes taken from the packet output
    bool link_ready = true;
    plazer_sim_sccb_fn sccb = nullptr;
    void *sccb_ctx = nullptr;
    bool scl_oe = false, sda_oe = false, pull = false;
};
#endif

struct plazer_sim {
    std::unique_ptr<VerilatedContext> ctx;
    std::unique_ptr<Vplazer_soc> top;
    uint64_t cycles = 0;  // since open (reset cycles excluded)
    uint64_t clocks = 0;  // every clock, for the waveform's time axis
    int last_err = 0;
#ifdef PLAZER_SIM_CAMERA
    camera_side cam;
#endif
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

#ifdef PLAZER_SIM_CAMERA
// Every PCLK edge before time t (ps).
static void pclk_until(plazer_sim *s, uint64_t t) {
    camera_side &c = s->cam;
    auto *top = s->top.get();
    while (c.next_pclk < t) {
        top->pclk = !top->pclk;
        if (!top->pclk) {  // falling: the next entry onto the pins, idle once the queue is played
            uint8_t pins = 0, data = 0;
            if (c.at < c.pins.size()) {
                pins = c.pins[c.at];
                data = c.data[c.at];
                c.at++;
            }
            top->cam_vsync = pins & 1;
            top->cam_href = (pins >> 1) & 1;
            top->cam_data = data;
        } else {
            c.pclks++;
            if (top->cam_vsync)
                c.in_frame = false;
            else if (top->cam_href && !c.in_frame) {
                c.in_frame = true;
                c.lit.push_back(top->laser ? 1 : 0);
            }
        }
        top->eval();
        c.next_pclk += c.pclk_half;
    }
}

// The sensor's SCCB side, fed only when the master moves a wire (and once more when the sensor moved SDA
// itself, as its next clock would see): the register-file model works on edges.
static void sccb_wires(plazer_sim *s) {
    camera_side &c = s->cam;
    auto *top = s->top.get();
    const bool scl_oe = top->sccb_scl_oe, sda_oe = top->sccb_sda_oe;
    if (!c.sccb || (scl_oe == c.scl_oe && sda_oe == c.sda_oe))
        return;
    c.scl_oe = scl_oe;
    c.sda_oe = sda_oe;
    const bool pull = c.sccb(c.sccb_ctx, !scl_oe, !(sda_oe || c.pull)) != 0;
    if (pull != c.pull) {
        c.pull = pull;
        c.sccb(c.sccb_ctx, !scl_oe, !(sda_oe || pull));
    }
    top->sccb_sda_i = !(sda_oe || c.pull);
}
#endif

static inline void settle(plazer_sim *s) {
#ifdef PLAZER_SIM_CAMERA
    pclk_until(s, s->clocks * s->cam.clk_ps + s->cam.clk_ps / 2);
#endif
    s->top->clk = 0;
    s->top->eval();
#ifdef PLAZER_TRACE
    dump(s, s->clocks * 10);
#endif
}

static inline void rise(plazer_sim *s) {
#ifdef PLAZER_SIM_CAMERA
    pclk_until(s, (s->clocks + 1) * s->cam.clk_ps);
    if (s->top->pkt_valid && s->cam.link_ready)  // the byte offered now is taken at this edge
        s->cam.packets.push_back(static_cast<uint8_t>(s->top->pkt_data));
#endif
    s->top->clk = 1;
    s->top->eval();
#ifdef PLAZER_SIM_CAMERA
    sccb_wires(s);
#endif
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

static plazer_sim *sim_new(const char *vcd_path) {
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
    return s;
}

static void sim_reset(plazer_sim *s, uint64_t reset_clocks) {
    bus_idle(s);
#ifdef PLAZER_SIM_CAMERA
    s->top->pkt_ready = s->cam.link_ready;
    s->top->sccb_sda_i = 1;
#endif
    s->top->rst = 1;
    for (uint64_t i = 0; i < reset_clocks; i++) {
        settle(s);
        rise(s);
    }
    s->top->rst = 0;
    s->cycles = 0;
#ifdef PLAZER_SIM_CAMERA
    s->cam.packets.clear();
    s->cam.lit.clear();
#endif
}

plazer_sim *plazer_sim_open(const char *vcd_path) {
    plazer_sim *s = sim_new(vcd_path);
    sim_reset(s, 4);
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

#ifdef PLAZER_SIM_CAMERA
plazer_sim *plazer_sim_open_camera(const char *vcd_path, uint64_t clk_ps, uint64_t pclk_ps) {
    plazer_sim *s = sim_new(vcd_path);
    s->cam.clk_ps = clk_ps;
    s->cam.pclk_half = pclk_ps / 2;
    s->cam.next_pclk = s->cam.pclk_half;
    // the pclk domain's reset is synchronous: held for several PCLKs as well as pipeline clocks
    sim_reset(s, 4 + (8 * pclk_ps + clk_ps - 1) / clk_ps);
    return s;
}

void plazer_sim_camera_sccb(plazer_sim *s, plazer_sim_sccb_fn fn, void *ctx) {
    s->cam.sccb = fn;
    s->cam.sccb_ctx = ctx;
}

void plazer_sim_camera_show(plazer_sim *s, const uint8_t *vsync, const uint8_t *href, const uint8_t *data,
                            size_t n) {
    camera_side &c = s->cam;
    if (c.at == c.pins.size()) {  // everything played: start the queue afresh
        c.pins.clear();
        c.data.clear();
        c.at = 0;
    }
    const size_t base = c.pins.size();
    c.pins.resize(base + n);
    c.data.resize(base + n);
    for (size_t i = 0; i < n; i++)
        c.pins[base + i] = static_cast<uint8_t>((vsync[i] & 1) | (href[i] & 1) << 1);
    std::memcpy(c.data.data() + base, data, n);
}

uint64_t plazer_sim_camera_pending(const plazer_sim *s) { return s->cam.pins.size() - s->cam.at; }

void plazer_sim_camera_play(plazer_sim *s) {
    bus_idle(s);
    while (s->cam.at < s->cam.pins.size()) {
        settle(s);
        rise(s);
    }
}

// Up to max of the oldest bytes of q into buf, removed from q; how many.
static size_t take(std::vector<uint8_t> &q, uint8_t *buf, size_t max) {
    const size_t n = q.size() < max ? q.size() : max;
    std::memcpy(buf, q.data(), n);
    q.erase(q.begin(), q.begin() + static_cast<std::ptrdiff_t>(n));
    return n;
}

size_t plazer_sim_camera_packets(plazer_sim *s, uint8_t *buf, size_t max) { return take(s->cam.packets, buf, max); }

size_t plazer_sim_camera_lit(plazer_sim *s, uint8_t *buf, size_t max) { return take(s->cam.lit, buf, max); }

void plazer_sim_camera_link(plazer_sim *s, int ready) {
    s->cam.link_ready = ready != 0;
    s->top->pkt_ready = s->cam.link_ready;
}

uint64_t plazer_sim_camera_pclks(const plazer_sim *s) { return s->cam.pclks; }
#endif

}  // extern "C"
