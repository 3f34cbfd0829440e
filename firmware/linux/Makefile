# Out-of-tree build of plazer.ko.
#   make KDIR=/usr/src/linux-headers-<ver>-amd64                      native
#   make KDIR=<armmp headers> ARCH=arm CROSS_COMPILE=arm-linux-gnueabihf-   DE1-SoC / qemu virt
# Extra kbuild flags (C=2 for sparse, W=1) pass through.
KDIR ?= /lib/modules/$(shell uname -r)/build

all:
	$(MAKE) -C $(KDIR) M=$(CURDIR) modules

clean:
	$(MAKE) -C $(KDIR) M=$(CURDIR) clean

.PHONY: all clean
