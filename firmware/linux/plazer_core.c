// SPDX-License-Identifier: MIT
/*
 * The portable driver core, compiled into the module unchanged (kbuild objects must live in this
 * folder).
 */
#include "../core/libplazer.c"
