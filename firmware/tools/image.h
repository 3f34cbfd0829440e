/* SPDX-License-Identifier: MIT */
/* Image input of plazer-capture: binary PPM (P6) / PGM (P5) with maxval <= 255, and raw RGB888 frames. */
#ifndef PLAZER_IMAGE_H
#define PLAZER_IMAGE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

struct image_src {
	FILE *f;
	const char *name;
	int raw;             /* raw RGB888 frames of width x height, back to back */
	int pnm_done;        /* a PNM file holds one image */
	uint32_t width, height;
};

/* 0 on success; otherwise fills err. */
int image_open(struct image_src *s, const char *path, int raw, uint32_t width, uint32_t height, char *err,
	       size_t errlen);
/*
 * Next frame as RGB888 into buf (room for max_width x max_height pixels): 1 = a frame, 0 = end of input, -1 = error
 * (err filled).  For PNM the size comes from the header (written to width and height); grey images are replicated
 * to R=G=B.
 */
int image_next(struct image_src *s, uint8_t *buf, uint32_t max_width, uint32_t max_height, uint32_t *width,
	       uint32_t *height, char *err, size_t errlen);
void image_close(struct image_src *s);

#endif
