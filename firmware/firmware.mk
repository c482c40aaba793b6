# firmware/: the ATmega328P (Uno/Nano) image, an ATmega2560 (Mega) build check, and the
# host-native GoogleTest run of the logic. Everything builds under $(BUILD)/firmware.
# The protocol codec is compiled from protocol/c in place through firmware/src/proto_shared.c
# (shared with the host and tests, and compiled the same way by platformio.ini).
# FW_ARDUINO_CORE=1 (default): built against Debian's Arduino core (its init(), main(),
# micros()), the same code path PlatformIO builds for real boards, so the ELF the emulator
# tests is the firmware users flash. FW_ARDUINO_CORE=0: no core linked (own main() and
# Timer0 clock, -DSNP_NO_ARDUINO_CORE; 0.3 KB smaller), built under build/firmware-nocore.
FW_ARDUINO_CORE ?= 1
FW_OUT := $(BUILD)/firmware$(if $(filter 1,$(FW_ARDUINO_CORE)),,-nocore)
FW_SRC_DIR := firmware/src
ARDUINO_AVR ?= /usr/share/arduino/hardware/arduino/avr
FW_CORE_DIR := $(ARDUINO_AVR)/cores/arduino
FW_CORE_C := wiring.c wiring_digital.c hooks.c
FW_CORE_CXX := main.cpp abi.cpp

# Logic: portable C, built for the AVR and for the host tests. The order still shapes the LTO
# image (reversed: +80 B); this one was searched (greedy moves, session 4: -12 B against
# session 3's order).
FW_LOGIC := servo.c hx711.c config.c events.c link.c gripper.c calib.c proto_shared.c scale.c app.c fault.c \
	commands.c vibrator.c
# Chip side: AVR only.
FW_AVR_ONLY := hal_avr.c uart_avr.c reset_cause.c
FW_PROTO_SRC := protocol/c/snp_proto.c protocol/c/snp_messages.c
FW_HDRS := $(wildcard $(FW_SRC_DIR)/*.h) protocol/c/snp_proto.h protocol/c/snp_messages.h $(FW_PROTO_SRC) firmware/firmware.mk

# Budgets on the ATmega328P (issue 3); StandardFirmata+Servo is the yardstick.
FW_FLASH_BUDGET := 8192
FW_RAM_BUDGET := 640
# On since session 6 (the Uno image fits): an image over either budget fails the build.
# `make firmware-build FW_BUDGET_STRICT=0` only reports it (OVER BUDGET on stderr).
FW_BUDGET_STRICT ?= 1

FW_WARN := -Wall -Wextra -Werror
# Size flags, each measured on the Uno image (make firmware-build, clean build; figures: the
# image without that one flag, re-measured in session 4 at 9,514 B): -mrelax turns calls/jumps
# into rcall/rjmp where they reach (-324 B); no hoisting of loop invariants into more registers
# (-480 B); no global CSE, which keeps more values live across calls (-130 B); call prologues
# and epilogues through libgcc (-116 B); no shrink-wrapping (registers saved once at entry, not
# on each path: -36 B); X not used as a base pointer (-36 B); no partial redundancy elimination
# (-10 B); outgoing arguments accumulated in the frame, not pushed per call (-4 B); no loop
# induction-variable canonicalisation (-2 B); no inlining of "small" functions and no switch
# conversion (0 B each now; the first was -42 B in session 3). -fno-toplevel-reorder (functions in source order) paid 18 B in session 3 and cost
# 20 B in session 4 (it also kept the core's unused static const pins, and so libgcc's
# __do_copy_data): dropped. -fno-split-wide-types (+78 B), -flto-partition=one (+50 B),
# -fno-early-inlining (+36 B), -fno-jump-tables (+22 B) and ~30 others measured no gain.
FW_SIZE_FLAGS := -mrelax -fno-move-loop-invariants -fno-tree-pre -fno-tree-loop-ivcanon \
	-fno-inline-small-functions -fno-gcse -fno-shrink-wrap -maccumulate-args
FW_AVR_COMMON = -Os -flto -mcall-prologues -mstrict-X -fno-tree-switch-conversion $(FW_SIZE_FLAGS) -ffunction-sections -fdata-sections -DF_CPU=16000000L -DARDUINO=10807 \
	-DARDUINO_ARCH_AVR $(if $(filter 1,$(FW_ARDUINO_CORE)),,-DSNP_NO_ARDUINO_CORE) -DDECIMAL_DIG=__DECIMAL_DIG__ \
	-I$(FW_SRC_DIR) -Iprotocol/c -I$(FW_CORE_DIR)
FW_CFLAGS := -std=gnu11
FW_CXXFLAGS := -std=gnu++11 -fno-exceptions -fno-threadsafe-statics -fpermissive

BUILD_TARGETS += firmware-build
NATIVE_TEST_TARGETS += firmware-native-test
.PHONY: firmware-build firmware-native-test firmware-size firmware-disasm

firmware-build: $(FW_OUT)/uno/firmware.hex $(FW_OUT)/mega/firmware.elf
	@$(MAKE) --no-print-directory -s firmware-size

# $(call fw_board,name,mcu,variant,board-define)
define fw_board
FW_$(1)_FLAGS := -mmcu=$(2) -I$(ARDUINO_AVR)/variants/$(3) -D$(4) $$(FW_AVR_COMMON)
FW_$(1)_OBJS := $$(addprefix $(FW_OUT)/$(1)/obj/,$$(FW_LOGIC:.c=.o) $$(FW_AVR_ONLY:.c=.o) firmware.o)
FW_$(1)_CORE_OBJS := $$(addprefix $(FW_OUT)/$(1)/core/,$$(FW_CORE_C:.c=.o) $$(FW_CORE_CXX:.cpp=.o))
FW_$(1)_CORE_LIB := $(if $(filter 1,$(FW_ARDUINO_CORE)),$(FW_OUT)/$(1)/core.a)

$(FW_OUT)/$(1)/obj/%.o: $(FW_SRC_DIR)/%.c $$(FW_HDRS)
	@mkdir -p $$(@D)
	avr-gcc $$(FW_$(1)_FLAGS) $$(FW_CFLAGS) $$(FW_WARN) -c $$< -o $$@
$(FW_OUT)/$(1)/obj/firmware.o: $(FW_SRC_DIR)/firmware.cpp $$(FW_HDRS)
	@mkdir -p $$(@D)
	avr-g++ $$(FW_$(1)_FLAGS) $$(FW_CXXFLAGS) $$(FW_WARN) -c $$< -o $$@
# The Arduino core is third-party code: built without -Werror, archived, linked on demand.
# It depends on this file too: a core built with other flags gave a different image size.
$(FW_OUT)/$(1)/core/%.o: $(FW_CORE_DIR)/%.c firmware/firmware.mk
	@mkdir -p $$(@D)
	avr-gcc $$(FW_$(1)_FLAGS) $$(FW_CFLAGS) -w -c $$< -o $$@
$(FW_OUT)/$(1)/core/%.o: $(FW_CORE_DIR)/%.cpp firmware/firmware.mk
	@mkdir -p $$(@D)
	avr-g++ $$(FW_$(1)_FLAGS) $$(FW_CXXFLAGS) -w -c $$< -o $$@
$(FW_OUT)/$(1)/core.a: $$(FW_$(1)_CORE_OBJS)
	rm -f $$@
	avr-gcc-ar rcs $$@ $$^
$(FW_OUT)/$(1)/firmware.elf: $$(FW_$(1)_OBJS) $$(FW_$(1)_CORE_LIB)
	avr-gcc $$(FW_$(1)_FLAGS) -Wl,--gc-sections $(FW_WARN) -o $$@ $$(FW_$(1)_OBJS) $$(FW_$(1)_CORE_LIB) -lm
$(FW_OUT)/$(1)/firmware.hex: $(FW_OUT)/$(1)/firmware.elf
	avr-objcopy -O ihex -R .eeprom $$< $$@
endef

$(eval $(call fw_board,uno,atmega328p,standard,ARDUINO_AVR_UNO))
$(eval $(call fw_board,mega,atmega2560,mega,ARDUINO_AVR_MEGA2560))

firmware-size: $(FW_OUT)/uno/firmware.elf $(FW_OUT)/mega/firmware.elf
	@FW_BUDGET_STRICT=$(FW_BUDGET_STRICT) firmware/tools/size_report.sh $(FW_OUT)/uno/firmware.elf $(FW_FLASH_BUDGET) $(FW_RAM_BUDGET) uno
	@firmware/tools/size_report.sh $(FW_OUT)/mega/firmware.elf 0 0 mega

firmware-disasm: $(FW_OUT)/uno/firmware.elf
	avr-objdump -d -S $< > $(FW_OUT)/uno/firmware.lst
	@echo $(FW_OUT)/uno/firmware.lst

# Host-native tests: the same logic sources against firmware/test/fake_hal.cpp.
FW_NATIVE := $(FW_OUT)/native
FW_TEST_SRC := $(wildcard firmware/test/*.cpp)
FW_HOST_CFLAGS := -std=gnu11 -O1 -g $(FW_WARN) -I$(FW_SRC_DIR) -Iprotocol/c
FW_HOST_CXXFLAGS := -std=c++17 -O1 -g $(FW_WARN) -I$(FW_SRC_DIR) -Iprotocol/c -Ifirmware/test
FW_NATIVE_OBJS := $(addprefix $(FW_NATIVE)/obj/,$(FW_LOGIC:.c=.o)) \
	$(patsubst firmware/test/%.cpp,$(FW_NATIVE)/test/%.o,$(FW_TEST_SRC))

$(FW_NATIVE)/obj/%.o: $(FW_SRC_DIR)/%.c $(FW_HDRS)
	@mkdir -p $(@D)
	gcc $(FW_HOST_CFLAGS) -c $< -o $@
$(FW_NATIVE)/test/%.o: firmware/test/%.cpp $(FW_HDRS) $(wildcard firmware/test/*.h)
	@mkdir -p $(@D)
	g++ $(FW_HOST_CXXFLAGS) -c $< -o $@
$(FW_NATIVE)/fw_tests: $(FW_NATIVE_OBJS)
	g++ -o $@ $^ -lgtest -lgtest_main -pthread

firmware-native-test: $(FW_NATIVE)/fw_tests
	$(FW_NATIVE)/fw_tests --gtest_brief=1
