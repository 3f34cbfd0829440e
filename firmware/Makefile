# PLazeR firmware: driver core tests, kernel module, user-space tool, static analysis, emulated ARM Linux.
# `make check` runs what needs no simulation; the pytest wrappers in tests/test_firmware*.py call the
# targets one by one.  Toolchain paths come from scripts/setup-toolchain.sh (run it first, as root).

TOOLCHAIN ?= /opt/plazer-toolchain
-include $(TOOLCHAIN)/.complete-v5
KDIR_AMD64 ?= /usr/src/linux-headers-6.1.0-58-amd64
KDIR_ARMMP ?= $(TOOLCHAIN)/root/usr/src/linux-headers-6.1.0-58-armmp
CHECKPATCH ?= $(TOOLCHAIN)/checkpatch/scripts/checkpatch.pl

B := build
CC ?= gcc
CROSS ?= arm-linux-gnueabihf-
# C99, everything a warning, every warning an error; no FMA contraction so the kernel-from-sigma doubles
# are computed exactly as Python computes them.
WARN := -Wall -Wextra -Werror -pedantic -Wshadow -Wconversion -Wno-sign-conversion -Wstrict-prototypes \
        -Wmissing-prototypes -Wformat=2 -Wundef
CSTD := -std=c99 -ffp-contract=off
INC := -Iinclude -Itests
SAN := -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer
CORE := core/libplazer.c
TOOL_SRC := tools/plazer_capture.c tools/transport.c tools/image.c
TOOL_INC := -Itools -Iinclude/uapi
SIM_HARNESS := ../sim/harness

.PHONY: all check test-native test-armhf sigma-native sigma-armhf tool tool-armhf modules module-amd64 \
        module-armmp cppcheck clang-tidy checkpatch qemu-test clean FORCE

all: test-native tool

$(B):
	mkdir -p $(B)

# ---- driver core unit tests -----------------------------------------------------------------------------
$(B)/test_core: tests/test_core.c tests/regmodel.c tests/regmodel.h $(CORE) include/*.h | $(B)
	$(CC) $(CSTD) -O1 -g $(WARN) $(SAN) $(INC) tests/test_core.c tests/regmodel.c $(CORE) -lm -o $@

$(B)/test_core.armhf: tests/test_core.c tests/regmodel.c tests/regmodel.h $(CORE) include/*.h | $(B)
	$(CROSS)gcc $(CSTD) -O2 -static $(WARN) $(INC) tests/test_core.c tests/regmodel.c $(CORE) -lm -o $@

$(B)/sigma_table: tests/sigma_table.c $(CORE) include/*.h | $(B)
	$(CC) $(CSTD) -O1 -g $(WARN) $(SAN) $(INC) tests/sigma_table.c $(CORE) -lm -o $@

$(B)/sigma_table.armhf: tests/sigma_table.c $(CORE) include/*.h | $(B)
	$(CROSS)gcc $(CSTD) -O2 -static $(WARN) $(INC) tests/sigma_table.c $(CORE) -lm -o $@

test-native: $(B)/test_core
	$(B)/test_core

test-armhf: $(B)/test_core.armhf
	qemu-arm-static $(B)/test_core.armhf

sigma-native: $(B)/sigma_table
sigma-armhf: $(B)/sigma_table.armhf

# ---- user-space tool --------------------------------------------------------------------------------------
$(B)/plazer-capture: $(TOOL_SRC) tools/*.h $(CORE) include/*.h include/uapi/*.h | $(B)
	$(CC) $(CSTD) -D_POSIX_C_SOURCE=200809L -O2 -g $(WARN) $(SAN) $(INC) $(TOOL_INC) $(TOOL_SRC) $(CORE) \
		-ldl -lm -o $@

$(B)/plazer-capture.armhf: $(TOOL_SRC) tools/*.h $(CORE) include/*.h include/uapi/*.h | $(B)
	$(CROSS)gcc $(CSTD) -D_POSIX_C_SOURCE=200809L -O2 -static $(WARN) $(INC) $(TOOL_INC) \
		-DPLAZER_NO_SIM $(TOOL_SRC) $(CORE) -lm -o $@

$(B)/fake_sim.so: tests/fake_sim.c tests/regmodel.c tests/regmodel.h $(CORE) include/*.h | $(B)
	$(CC) $(CSTD) -O1 -g -fPIC -shared $(WARN) $(INC) tests/fake_sim.c tests/regmodel.c $(CORE) -o $@

$(B)/fil_recovery: tests/fil_recovery.c tools/transport.c tools/*.h $(CORE) include/*.h | $(B)
	$(CC) $(CSTD) -D_POSIX_C_SOURCE=200809L -O2 -g $(WARN) $(SAN) $(INC) $(TOOL_INC) tests/fil_recovery.c \
		tools/transport.c $(CORE) -ldl -lm -o $@

# Linked against a camera build of the Verilator SoC: SIM_LIB is its libplazer_sim.so (the "lib" that
# `python -m plazer.sim.verilator_soc --print-build --camera` prints).  Always relinked: the library's
# folder is its RTL's cache key, so another build is another path.
$(B)/fil_camera: tests/fil_camera.c $(CORE) include/*.h $(SIM_HARNESS)/plazer_sim.h FORCE | $(B)
	@test -n "$(SIM_LIB)" || { echo "fil_camera: make $@ SIM_LIB=<libplazer_sim.so of a camera build>"; exit 2; }
	$(CC) $(CSTD) -O2 -g $(WARN) $(SAN) $(INC) -I$(SIM_HARNESS) -DPLAZER_SIM_CAMERA tests/fil_camera.c $(CORE) \
		$(SIM_LIB) -Wl,-rpath,$(dir $(SIM_LIB)) -lm -o $@

FORCE:

tool: $(B)/plazer-capture $(B)/fake_sim.so $(B)/fil_recovery
tool-armhf: $(B)/plazer-capture.armhf

# ---- kernel module (built in a copy so the amd64 and arm objects never mix) --------------------------------
define module_tree
	rm -rf $(B)/$(1) && mkdir -p $(B)/$(1)/linux
	cp linux/Kbuild linux/Makefile linux/*.c $(B)/$(1)/linux/
	ln -sfn $(CURDIR)/core $(B)/$(1)/core
	ln -sfn $(CURDIR)/include $(B)/$(1)/include
endef

module-amd64: | $(B)
	$(call module_tree,mod-amd64)
	$(MAKE) -C $(KDIR_AMD64) M=$(CURDIR)/$(B)/mod-amd64/linux W=1 C=2 modules 2>&1 | tee $(B)/mod-amd64.log
	test -f $(B)/mod-amd64/linux/plazer.ko

module-armmp: | $(B)
	$(call module_tree,mod-armmp)
	$(MAKE) -C $(KDIR_ARMMP) M=$(CURDIR)/$(B)/mod-armmp/linux ARCH=arm CROSS_COMPILE=$(CROSS) W=1 C=2 \
		modules 2>&1 | tee $(B)/mod-armmp.log
	test -f $(B)/mod-armmp/linux/plazer.ko

modules: module-amd64 module-armmp

# ---- static analysis ------------------------------------------------------------------------------------------
# variableScope is suppressed: the kernel coding style (which the core follows, it is built into plazer.ko)
# declares variables at the top of a block.
cppcheck:
	cppcheck --error-exitcode=1 --enable=warning,style,performance,portability --std=c99 --inline-suppr \
		--suppress=missingIncludeSystem --suppress=variableScope -Iinclude -Itests -Itools -Iinclude/uapi \
		-I$(SIM_HARNESS) -D__GNUC__ -DPLAZER_SIM_CAMERA -UPLAZER_NO_SIM \
		core tests tools qemu

clang-tidy:
	clang-tidy --quiet --warnings-as-errors='*' \
		--checks='-*,bugprone-*,cert-*,clang-analyzer-*,misc-*,portability-*,-bugprone-easily-swappable-parameters,-cert-err33-c,-misc-include-cleaner,-bugprone-reserved-identifier,-cert-dcl37-c,-cert-dcl51-cpp' \
		$(CORE) tests/test_core.c tests/regmodel.c tests/fake_sim.c tests/sigma_table.c tests/fil_recovery.c \
		tests/fil_camera.c $(TOOL_SRC) qemu/plazer_test.c -- $(CSTD) -D_GNU_SOURCE $(INC) $(TOOL_INC) \
		-I$(SIM_HARNESS) -DPLAZER_SIM_CAMERA

# The driver and the uapi header get the full --strict check.  The portable core keeps the C99 fixed-width
# types (uint32_t, not u32) on purpose, since it is also built outside the kernel, so PREFER_KERNEL_TYPES
# is the one check ignored for it.
checkpatch:
	$(CHECKPATCH) --no-tree --strict --show-types -f linux/plazer_drv.c linux/plazer_core.c \
		include/uapi/plazer.h
	$(CHECKPATCH) --no-tree --strict --show-types --ignore PREFER_KERNEL_TYPES -f core/libplazer.c \
		include/libplazer.h

# ---- emulated ARM Linux ----------------------------------------------------------------------------------------
qemu-test: module-armmp
	qemu/run-qemu-test.sh

clean:
	rm -rf $(B)
