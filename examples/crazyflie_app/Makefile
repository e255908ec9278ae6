# The NMPC attitude controller as the Crazyflie's out-of-tree controller (README.md):
#
#   make -C examples/crazyflie_app CRAZYFLIE_BASE=/path/to/crazyflie-firmware
#
# builds build/cf2.elf (and cf2.bin) with the firmware's own build (its tools/make/oot.mk,
# Kbuild). The float controller is generated first, from NMPC_CONFIG into src/nmpc/, with
# `attitude-nmpc generate` whenever it is missing or older than the configuration.

ifeq ($(CRAZYFLIE_BASE),)
$(error set CRAZYFLIE_BASE to a checkout of bitcraze/crazyflie-firmware with its submodules)
endif
CRAZYFLIE_BASE := $(abspath $(CRAZYFLIE_BASE))

NMPC_CONFIG ?= $(CURDIR)/../crazyflie.toml
NMPC_NAME ?= crazyflie
ATTITUDE_NMPC ?= attitude-nmpc
NMPC_DIR := $(CURDIR)/src/nmpc
export NMPC_NAME # read by src/Kbuild

OOT := $(CURDIR)
OOT_CONFIG := $(CURDIR)/app-config
# FreeRTOS's task-switch hooks in every file of the firmware's build (tasks.c calls them): the
# NMPC step's own cycles, without the other tasks' (src/task_switch_hooks.h). oot.mk hands
# EXTRA_CFLAGS to the firmware's kbuild.
EXTRA_CFLAGS += -include $(CURDIR)/src/task_switch_hooks.h

# The default goal: generate, then the firmware's `all` (tools/make/oot.mk).
all: $(NMPC_DIR)/$(NMPC_NAME).h

$(NMPC_DIR)/$(NMPC_NAME).h: $(NMPC_CONFIG)
	rm -rf $(NMPC_DIR)
	$(ATTITUDE_NMPC) generate $(NMPC_CONFIG) -o $(NMPC_DIR) --precision float --name $(NMPC_NAME)

include $(CRAZYFLIE_BASE)/tools/make/oot.mk
