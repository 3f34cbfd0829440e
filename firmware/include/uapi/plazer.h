/* SPDX-License-Identifier: (GPL-2.0 WITH Linux-syscall-note) OR MIT */
/*
 * PLazeR laser-line processor: the /dev/plazer ioctl ABI.
 *
 * All structures have fixed-size fields, natural alignment and explicit padding, so the layout is
 * the same for 32-bit (armhf) and 64-bit user space; user pointers travel as __u64.  Reserved
 * fields and padding must be zero on input (-EINVAL otherwise) so they can gain a meaning later
 * without a new ioctl number.
 *
 * Every open file has its own configuration: PLAZER_IOC_CONFIGURE stores it in the file, and
 * PLAZER_IOC_PROCESS programs the device with it and runs one frame while holding the device's
 * mutex, so concurrent users never interleave frames or see each other's settings.
 *
 * Errors (errno):
 *   EINVAL   bad field value, non-zero reserved field, wrong length, not configured
 *   EFAULT   a user pointer is not readable / writable for its whole length
 *   ERANGE   a value exceeds what the device instance supports (width, height, taps)
 *   ETIMEDOUT the frame did not finish within timeout_ms
 *   EIO      the device flagged an error for this frame (read PLAZER_IOC_STATUS for the flags)
 *   EAGAIN   O_NONBLOCK and another user is processing a frame
 *   EINTR / ERESTARTSYS  a signal arrived while waiting for the device mutex or the frame
 *   ENOTTY   unknown ioctl
 */
#ifndef _UAPI_PLAZER_H
#define _UAPI_PLAZER_H

#include <linux/ioctl.h>
#include <linux/types.h>

#define PLAZER_IOC_MAX_TAPS 15

struct plazer_ioc_config {
	__u16 width;              /* pixels per line, 1..max_width */
	__u16 height;             /* lines per frame, 1..max_height */
	__u8 threshold;           /* 0..255 */
	__u8 taps;                /* odd, 3..device taps */
	__u8 shift;               /* 0..15 normalisation shift of the kernel */
	__u8 weight_mode;         /* 0 sub-pixel, 1 binary */
	__u8 segment_mode;        /* 0 all lit pixels, 1 strongest segment */
	__u8 pad0[3];             /* must be 0 */
	__u32 min_weight;         /* 0..2^18-1 */
	__u16 channel_weights[3]; /* r, g, b: 0..256 */
	/* full symmetric kernel, coef[taps..] must be 0, each 0..4095 */
	__u16 coef[PLAZER_IOC_MAX_TAPS];
	__u32 reserved[4];        /* must be 0 */
};

struct plazer_ioc_frame {
	__u64 pixels;        /* in: user pointer to width*height RGB888 pixels, row-major */
	__u64 columns;       /* in: user pointer to __u16[width] for column positions, or 0 */
	__u64 rows;          /* in: user pointer to __u16[height] for row positions, or 0 */
	__u32 pixels_len;    /* in: bytes at pixels; must be exactly width*height*3 */
	__u32 columns_len;   /* in: entries at columns; >= width unless columns == 0 */
	__u32 rows_len;      /* in: entries at rows; >= height unless rows == 0 */
	__u32 timeout_ms;    /* in: 1..60000, 0 = driver default (1000) */
	__u32 frame_count;   /* out: device frame counter after this frame */
	__u32 cycles;        /* out: device cycles spent on this frame */
	__u32 reserved[2];   /* must be 0 */
};

/* Positions of the last frame the device finished (whoever ran it), with the size it was run at. */
struct plazer_ioc_results {
	__u64 columns;       /* in: user pointer to __u16[columns_len], or 0 */
	__u64 rows;          /* in: user pointer to __u16[rows_len], or 0 */
	__u32 columns_len;   /* in: entries at columns; >= width unless columns == 0 */
	__u32 rows_len;      /* in: entries at rows; >= height unless rows == 0 */
	__u32 width;         /* out: columns written (0 before the first frame: -EINVAL) */
	__u32 height;        /* out: rows written */
	__u32 reserved[2];   /* must be 0 */
};

struct plazer_ioc_status {
	__u32 id;
	__u32 version;
	__u32 max_width;
	__u32 max_height;
	__u32 taps;
	__u32 fifo_depth;
	__u32 status;        /* raw status register */
	__u32 errors;        /* raw sticky error flags */
	__u32 frame_count;
	__u32 cycles;
	__u32 stall_cycles;
	__u32 fifo_level;
	__u32 reserved[4];   /* out: 0 */
};

#define PLAZER_IOC_MAGIC 0xB7
#define PLAZER_IOC_CONFIGURE    _IOW(PLAZER_IOC_MAGIC, 1, struct plazer_ioc_config)
#define PLAZER_IOC_PROCESS      _IOWR(PLAZER_IOC_MAGIC, 2, struct plazer_ioc_frame)
#define PLAZER_IOC_STATUS       _IOR(PLAZER_IOC_MAGIC, 3, struct plazer_ioc_status)
#define PLAZER_IOC_CLEAR_ERRORS _IOW(PLAZER_IOC_MAGIC, 4, __u32)
#define PLAZER_IOC_RESET        _IO(PLAZER_IOC_MAGIC, 5)
#define PLAZER_IOC_RESULTS      _IOWR(PLAZER_IOC_MAGIC, 6, struct plazer_ioc_results)

#endif /* _UAPI_PLAZER_H */
