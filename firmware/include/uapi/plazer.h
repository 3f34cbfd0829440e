/* SPDX-License-Identifier: (GPL-2.0 WITH Linux-syscall-note) OR MIT */
/*
 * PLazeR laser-line processor: the /dev/plazer ioctl ABI, version 2, and the frame records read()
 * returns.
 *
 * All structures have fixed-size fields, natural alignment and explicit padding, so the layout is
 * the same for 32-bit (armhf) and 64-bit user space; user pointers travel as __u64.  Reserved
 * fields and padding must be zero on input (-EINVAL otherwise) so they can gain a meaning later
 * without a new ioctl number.
 *
 * Versions.  PLAZER_IOC_VERSION returns PLAZER_IOC_ABI_VERSION; every structure also carries the
 * version its caller was built for in abi, which must equal the module's.  ABI 2 (spec 2: any frame
 * up to 4096x4096, positions whose fraction bits depend on the device, measurement windows) gave
 * every frame, results and status ioctl a new number; the numbers of ABI 1 are refused with EPROTO,
 * so a caller of ABI 1 never misreads positions of another format: it must be rebuilt against this
 * header.  Additions that leave every existing layout and number as it is do not change the
 * version: new ioctls (a module without them answers ENOTTY) and reserved output fields given a
 * meaning whose 0 says what an older module means (STATUS's pipe_caps, a record's source).
 *
 * Every open file has its own configuration: PLAZER_IOC_CONFIGURE stores it in the file, and
 * PLAZER_IOC_PROCESS programs the device with it and runs one frame while holding the device's
 * mutex, so concurrent users never interleave frames or see each other's settings.
 *
 * Positions.  A frame's results are one __u16 array in the pipeline's order: for each window
 * that is on, in window order, its x1 - x0 column positions (if its axis has COLS: the laser
 * row in frame columns x0..x1-1), then its y1 - y0 row positions (if it has ROWS).  Each is
 * unsigned fixed point with pos_frac_bits fraction bits (6: Q10.6, 5: Q11.5, 4: Q12.4; reported
 * by STATUS and with the results), 0xFFFF where nothing was lit.
 *
 * Reading frames.  Besides the ioctls, read() returns the results of finished frames as records,
 * so a program can wait for them with poll()/select() instead of running the frame itself: every
 * frame that finishes through PLAZER_IOC_PROCESS (whichever file ran it) becomes the frame waiting
 * on each open file, which poll() reports as POLLIN | POLLRDNORM.  read() copies it as one struct
 * plazer_frame_header followed by header.positions_written __u16 positions, the same array
 * PLAZER_IOC_RESULTS returns, and returns header.size bytes.  A file sees the frames finished after
 * it was opened, each at most once; when several finish before it reads, it gets the newest
 * (sequence tells how many it missed).  A failed frame, PLAZER_IOC_RESET or a frame that faults
 * before finishing leaves nothing waiting (the results areas no longer hold a finished frame).
 * read() errors:
 *   EINVAL   the buffer is smaller than the whole record (the record stays waiting: nothing is ever
 *            copied in part); sizeof(struct plazer_frame_header) + 2 * PLAZER_FRAME_MAX_POSITIONS
 *            bytes fit any record
 *   EAGAIN   O_NONBLOCK and no frame is waiting, or another user is processing a frame
 *   ERESTARTSYS  a signal arrived while waiting for a frame (the call restarts or fails with EINTR)
 *   ENODEV   the device was unbound (poll() then reports POLLERR | POLLHUP)
 *   EFAULT   the buffer is not writable for the record's length (the record stays waiting)
 * A module without read() reports frame_version 0 in PLAZER_IOC_STATUS; a reader must check that
 * header.version is the PLAZER_FRAME_VERSION it was built for before using the rest.
 *
 * Camera frames.  On a build with a camera input (the CAMERA bit of PLAZER_IOC_STATUS pipe_caps,
 * PLAZER_PIPE_CAPS_CAMERA_MASK in plazer_regs.h; other builds answer EOPNOTSUPP to the camera
 * ioctls but for their argument checks), the sensor is reached through PLAZER_IOC_SCCB and
 * PLAZER_IOC_CAMERA_START makes the camera the frame source, with the calling file's
 * PLAZER_IOC_CONFIGURE configuration (frame size, pipeline settings, windows).  From then on every
 * sensor frame the device finishes raises the frame-done interrupt, and the driver (its threaded
 * handler, holding the device mutex) copies that frame's positions out of the results areas into a
 * kernel buffer and publishes it as the record read() returns, with source
 * PLAZER_FRAME_SOURCE_CAMERA: the same format, the same rules (each open file sees the frames
 * finished after it was opened, the newest when several finished before it read).  sequence then
 * advances by the frames the device finished since the previous camera record (its FRAME_COUNT), so
 * a gap is a frame this reader, or the driver, missed.  A frame whose results changed under the
 * copy (FRAME_COUNT moved: the next frame was committed meanwhile) is never delivered: it is
 * counted in PLAZER_IOC_CAMERA_STATUS torn, and the newer frame comes with its own interrupt.
 * errors holds the ERRORS flags of the interrupts since the previous camera record (the driver
 * acknowledges them so the line can fall).  While the camera streams, PLAZER_IOC_PROCESS is refused
 * (EBUSY) and PLAZER_IOC_RESULTS returns the last camera record's positions.  The camera streams
 * until PLAZER_IOC_CAMERA_STOP, PLAZER_IOC_RESET or the unbind, whichever file started it.
 *
 * Errors (errno):
 *   EINVAL   bad field value, non-zero reserved field, wrong length, not configured
 *   EPROTO   an ioctl of another ABI version (ABI 1), or abi != PLAZER_IOC_ABI_VERSION
 *   EFAULT   a user pointer is not readable / writable for its whole length
 *   ERANGE   a value exceeds what the device instance supports (width, height, taps, windows)
 *   ENOSPC   positions_len is below the frame's number of results (positions_written says how many)
 *   ETIMEDOUT the frame did not finish within timeout_ms
 *   EIO      the device flagged an error for this frame (read PLAZER_IOC_STATUS for the flags)
 *   EAGAIN   O_NONBLOCK and another user is processing a frame
 *   EINTR / ERESTARTSYS  a signal arrived while waiting for the device mutex or the frame
 *   ENOTTY   unknown ioctl
 *   EBUSY    PLAZER_IOC_PROCESS while the camera streams
 *   EOPNOTSUPP  a camera ioctl on a build without a camera input
 *   ENXIO    PLAZER_IOC_SCCB: nobody answered (no sensor, no power or XCLK, wrong address)
 * A camera setting the build cannot do (laser alternate without a background store) is ERANGE.
 */
#ifndef _UAPI_PLAZER_H
#define _UAPI_PLAZER_H

#include <linux/ioctl.h>
#include <linux/types.h>

#define PLAZER_IOC_ABI_VERSION 2
#define PLAZER_IOC_MAX_TAPS 15
#define PLAZER_IOC_MAX_WINDOWS 4

struct plazer_ioc_config {
	__u32 abi;                /* PLAZER_IOC_ABI_VERSION */
	__u16 width;              /* pixels per line, 1..max_width */
	__u16 height;             /* lines per frame, 1..max_height */
	__u8 threshold;           /* 0..255 */
	__u8 taps;                /* odd, 3..device taps */
	__u8 shift;               /* 0..15 normalisation shift of the kernel */
	__u8 weight_mode;         /* 0 sub-pixel, 1 binary */
	__u8 segment_mode;        /* 0 all lit pixels, 1 strongest segment */
	__u8 windows;             /* windows used, 1..device windows; the device's others are off */
	__u8 pad0[2];             /* must be 0 */
	__u32 min_weight;         /* 0..2^min_weight_bits-1 of the device */
	__u16 channel_weights[3]; /* r, g, b: 0..256 */
	/* full symmetric kernel, coef[taps..] must be 0, each 0..4095 */
	__u16 coef[PLAZER_IOC_MAX_TAPS];
	/* window n: [win_x0, win_x1) x [win_y0, win_y1) in pixels; entries >= windows: 0 */
	__u16 win_x0[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_y0[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_x1[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_y1[PLAZER_IOC_MAX_WINDOWS];
	__u8 win_axis[PLAZER_IOC_MAX_WINDOWS]; /* 0 off, 1 cols, 2 rows, 3 both; one on at least */
	__u32 reserved[4];        /* must be 0 */
};

struct plazer_ioc_frame {
	__u32 abi;               /* in: PLAZER_IOC_ABI_VERSION */
	__u32 pixels_len;        /* in: bytes at pixels; must be exactly width*height*3 */
	__u64 pixels;            /* in: user pointer to width*height RGB888 pixels, row-major */
	__u64 positions;         /* in: user pointer to __u16[positions_len], or 0 */
	__u32 positions_len;     /* in: entries at positions; >= the frame's results unless 0 */
	__u32 timeout_ms;        /* in: 1..60000, 0 = driver default (1000) */
	__u32 frame_count;       /* out: device frame counter after this frame */
	__u32 cycles;            /* out: device cycles spent on this frame */
	__u32 positions_written; /* out: results of the frame (written when positions != 0) */
	__u32 pos_frac_bits;     /* out: fraction bits of the positions */
	__u32 reserved[2];       /* must be 0 */
};

/*
 * Positions of the last frame the device finished (whoever ran it), with the size and windows it
 * was run with.  There is none (-EINVAL) before the first, after PLAZER_IOC_RESET and after a frame
 * that failed, since a failed frame leaves the results areas part overwritten.
 */
struct plazer_ioc_results {
	__u32 abi;               /* in: PLAZER_IOC_ABI_VERSION */
	__u32 positions_len;     /* in: entries at positions */
	__u64 positions;         /* in: user pointer to __u16[positions_len], or 0 */
	__u32 positions_written; /* out: results of that frame */
	__u32 pos_frac_bits;     /* out */
	__u32 width;             /* out */
	__u32 height;            /* out */
	__u16 win_x0[PLAZER_IOC_MAX_WINDOWS]; /* out: the windows the frame was run with */
	__u16 win_y0[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_x1[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_y1[PLAZER_IOC_MAX_WINDOWS];
	__u8 win_axis[PLAZER_IOC_MAX_WINDOWS];
	__u32 reserved[3];       /* must be 0 */
};

struct plazer_ioc_status {
	__u32 abi;           /* out: PLAZER_IOC_ABI_VERSION */
	__u32 id;
	__u32 version;       /* spec version of the device (VERSION register) */
	__u32 max_width;
	__u32 max_height;
	__u32 taps;
	__u32 windows;
	__u32 pos_frac_bits;
	__u32 fifo_depth;
	__u32 status;        /* raw status register */
	__u32 errors;        /* raw sticky error flags */
	__u32 frame_count;
	__u32 cycles;
	__u32 stall_cycles;
	__u32 fifo_level;
	__u32 frame_version; /* PLAZER_FRAME_VERSION of the records read() returns; 0: no read() */
	/* raw PIPE_CAPS: CAMERA, BACKGROUND, PACKETS say what the build has; older modules: 0 */
	__u32 pipe_caps;
	__u32 reserved[3];   /* out: 0 */
};

#define PLAZER_FRAME_VERSION 1
/* most positions of any record: PLAZER_IOC_MAX_WINDOWS windows of 4096 columns and 4096 rows */
#define PLAZER_FRAME_MAX_POSITIONS 32768

/*
 * Header of a record read() returns; positions_written __u16 positions follow it directly, in the
 * order of PLAZER_IOC_RESULTS (each window's win_cols columns, then its win_rows rows).
 */
struct plazer_frame_header {
	__u32 version;           /* PLAZER_FRAME_VERSION */
	__u32 size;              /* bytes of the record: this header and 2 * positions_written */
	__u32 sequence;          /* frames finished since the device was bound, 1 for the first */
	__u32 frame_count;       /* device frame counter after this frame */
	__u32 cycles;            /* device cycles spent on this frame */
	__u32 errors;            /* sticky error flags, read from the device just after the frame */
	__u32 positions_written; /* positions after the header */
	__u32 pos_frac_bits;     /* fraction bits of the positions */
	__u32 width;             /* the frame's size */
	__u32 height;
	__u32 windows;           /* windows the frame was run with; the entries beyond are 0 */
	__u16 win_x0[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_y0[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_x1[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_y1[PLAZER_IOC_MAX_WINDOWS];
	__u16 win_cols[PLAZER_IOC_MAX_WINDOWS]; /* column positions of window n in the record */
	__u16 win_rows[PLAZER_IOC_MAX_WINDOWS]; /* row positions of window n */
	__u8 win_axis[PLAZER_IOC_MAX_WINDOWS];
	__u32 source;            /* PLAZER_FRAME_SOURCE_HOST (PROCESS) or _CAMERA */
	__u32 reserved[3];       /* 0 */
};

#define PLAZER_FRAME_SOURCE_HOST 0
#define PLAZER_FRAME_SOURCE_CAMERA 1

/* One sensor register access over the SCCB (the sensor's configuration bus, I2C-like) */
struct plazer_ioc_sccb {
	__u32 abi;          /* in: PLAZER_IOC_ABI_VERSION */
	__u8 device;        /* in: 7-bit SCCB address (OV7670 0x21, OV5640 0x3C) */
	__u8 wide;          /* in: 0: 8-bit register addresses, 1: 16-bit (OV5640) */
	__u8 op;            /* in: PLAZER_SCCB_WRITE or PLAZER_SCCB_READ */
	__u8 value;         /* in: the byte to write; out: the byte read */
	__u16 reg;          /* in: register address, 0..255 unless wide */
	__u8 pad0[2];       /* must be 0 */
	__u32 reserved[2];  /* must be 0 */
};

#define PLAZER_SCCB_WRITE 0
#define PLAZER_SCCB_READ 1

/* PLAZER_IOC_CAMERA_START: how the camera input takes the sensor's frames */
struct plazer_ioc_camera {
	__u32 abi;          /* in: PLAZER_IOC_ABI_VERSION */
	__u8 format;        /* in: 0 RGB565, 1 YUV422, 2 RAW8 (the red sites of an RGGB mosaic) */
	__u8 swap;          /* in: 1: the sensor sends each pixel's two bytes in the other order */
	__u8 laser;         /* in: 0 off, 1 on, 2 alternate (every other frame; background store) */
	__u8 pad0;          /* must be 0 */
	__u32 reserved[4];  /* must be 0 */
};

/* PLAZER_IOC_CAMERA_STATUS: what the camera input measured and what the driver delivered */
struct plazer_ioc_camera_status {
	__u32 abi;          /* out: PLAZER_IOC_ABI_VERSION */
	__u32 streaming;    /* 1 from PLAZER_IOC_CAMERA_START to the stop */
	__u32 ctrl;         /* raw CAMERA_CTRL */
	/* CAMERA_STATUS flags (SIZE_MISMATCH, OVERFLOW) seen since PLAZER_IOC_CAMERA_START */
	__u32 errors;
	__u32 width;        /* CAMERA_SIZE: the sensor's latest complete frame as measured */
	__u32 height;
	__u32 period;       /* CAMERA_PERIOD: pipeline clocks between the last two VSYNCs */
	__u32 frames;       /* CAMERA_FRAMES: camera frames the pipeline took since reset */
	__u32 dropped;      /* CAMERA_DROPPED: camera frames the device lost since reset */
	__u32 records;      /* camera records published since PLAZER_IOC_CAMERA_START */
	__u32 torn;         /* camera frames not published: a newer one committed during the copy */
	__u32 reserved[5];  /* out: 0 */
};

#define PLAZER_IOC_MAGIC 0xB7
#define PLAZER_IOC_VERSION      _IOR(PLAZER_IOC_MAGIC, 0, __u32)
#define PLAZER_IOC_CLEAR_ERRORS _IOW(PLAZER_IOC_MAGIC, 4, __u32)
#define PLAZER_IOC_RESET        _IO(PLAZER_IOC_MAGIC, 5)
#define PLAZER_IOC_CONFIGURE    _IOW(PLAZER_IOC_MAGIC, 11, struct plazer_ioc_config)
#define PLAZER_IOC_PROCESS      _IOWR(PLAZER_IOC_MAGIC, 12, struct plazer_ioc_frame)
#define PLAZER_IOC_STATUS       _IOR(PLAZER_IOC_MAGIC, 13, struct plazer_ioc_status)
#define PLAZER_IOC_RESULTS      _IOWR(PLAZER_IOC_MAGIC, 16, struct plazer_ioc_results)
#define PLAZER_IOC_SCCB         _IOWR(PLAZER_IOC_MAGIC, 20, struct plazer_ioc_sccb)
#define PLAZER_IOC_CAMERA_START _IOW(PLAZER_IOC_MAGIC, 21, struct plazer_ioc_camera)
#define PLAZER_IOC_CAMERA_STOP  _IO(PLAZER_IOC_MAGIC, 22)
#define PLAZER_IOC_CAMERA_STATUS _IOR(PLAZER_IOC_MAGIC, 23, struct plazer_ioc_camera_status)

/* ABI 1's numbers (configure, process, status, results), refused with EPROTO */
#define PLAZER_IOC_ABI1_CONFIGURE 0x4044b701
#define PLAZER_IOC_ABI1_PROCESS 0xc038b702
#define PLAZER_IOC_ABI1_STATUS 0x8040b703
#define PLAZER_IOC_ABI1_RESULTS 0xc028b706

#endif /* _UAPI_PLAZER_H */
