// SPDX-License-Identifier: MIT
/*
 * Reads "sigma taps shift" lines (sigma as Python's repr, which round-trips through strtod exactly) and
 * prints plazer_kernel_from_sigma's result, "error <code>" otherwise, so the pytest wrapper can compare the
 * C core with plazer.model.kernel_from_sigma over a sweep, natively and under qemu-arm-static.
 */
#include <stdio.h>
#include <stdlib.h>

#include "libplazer.h"

int main(void)
{
	char line[256];
	double sigma;
	unsigned int taps, shift, i;
	uint32_t k[PLAZER_MAX_TAPS_ANY];
	int err;

	while (fgets(line, sizeof(line), stdin)) {
		char *p = line, *end;

		sigma = strtod(p, &end);
		if (end == p) {
			printf("parse\n");
			continue;
		}
		p = end;
		taps = (unsigned int)strtoul(p, &end, 10);
		if (end == p) {
			printf("parse\n");
			continue;
		}
		p = end;
		shift = (unsigned int)strtoul(p, &end, 10);
		if (end == p) {
			printf("parse\n");
			continue;
		}
		err = plazer_kernel_from_sigma(sigma, taps, shift, k);
		if (err) {
			printf("error %d\n", err);
			continue;
		}
		for (i = 0; i < taps; i++)
			printf(i ? " %u" : "%u", (unsigned int)k[i]);
		printf("\n");
	}
	return 0;
}
