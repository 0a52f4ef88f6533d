# rovfw: the reference firmware of the tether link (docs/firmware.md).
#
#   make host       the POSIX port (firmware-in-the-loop with autopilot-sitl --hil)
#   make fuzz       the framer's fuzz harness, with AddressSanitizer and UBSan
#   make drivers    the Mega port's sensor drivers on the host, against simulated I2C devices
#   make mega2560   the Arduino Mega 2560 port (needs gcc-avr and avr-libc); prints its size
#
# The MAVLink C headers are generated into $(BUILD)/mavlink by pymavlink's mavgen, from the
# common.xml that ships inside the installed pymavlink: nothing is vendored or downloaded.

PYTHON ?= python3
BUILD ?= build
CC ?= cc
AVR_CC ?= avr-gcc
AVR_SIZE ?= avr-size
AVR_OBJCOPY ?= avr-objcopy

STRICT := -std=c99 -Wall -Wextra -Werror -pedantic -Wshadow -Wconversion -Wno-sign-conversion
MAVDIR := $(BUILD)/mavlink
MAVSTAMP := $(MAVDIR)/.generated
# -isystem: the strict warnings apply to our code, not to the generated headers
INC := -Icore -isystem $(MAVDIR)
CORE := core/rovfw.c
CORE_H := core/rovfw.h core/rovfw_mavlink.h

.PHONY: all host fuzz poll drivers mega2560 clean
all: host

$(MAVSTAMP):
	@mkdir -p $(MAVDIR)
	$(PYTHON) -c "import os, pymavlink; print(os.path.join(os.path.dirname(pymavlink.__file__), 'dialects', 'v20', 'common.xml'))" > $(MAVDIR)/.xml
	$(PYTHON) -m pymavlink.tools.mavgen --lang=C --wire-protocol=2.0 --output=$(MAVDIR) "$$(cat $(MAVDIR)/.xml)" > $(MAVDIR)/.mavgen.log
	@touch $@

host: $(BUILD)/host/rovfw-host
$(BUILD)/host/rovfw-host: $(CORE) $(CORE_H) ports/host/main.c $(MAVSTAMP)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O2 $(INC) -o $@ ports/host/main.c $(CORE) -lm

fuzz: $(BUILD)/fuzz/rovfw-fuzz
$(BUILD)/fuzz/rovfw-fuzz: $(CORE) $(CORE_H) tools/fuzz_parser.c tools/host_config.h $(MAVSTAMP)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all \
		-fno-omit-frame-pointer -DROVFW_TABLE_IN_FLASH $(INC) -o $@ tools/fuzz_parser.c $(CORE) -lm

# rovfw_poll (the embedded pace) on a simulated board (tests/test_firmware_c.py)
poll: $(BUILD)/poll/poll-host
$(BUILD)/poll/poll-host: $(CORE) $(CORE_H) tools/poll_host.c tools/host_config.h $(MAVSTAMP)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all $(INC) \
		-o $@ tools/poll_host.c $(CORE) -lm

# the Mega's sensor drivers on the host, against simulated I2C devices (tests/test_firmware_c.py)
drivers: $(BUILD)/drivers/drivers-host
$(BUILD)/drivers/drivers-host: tools/drivers_host.c ports/mega2560/ms5803.c ports/mega2560/mpu9250.c $(wildcard ports/mega2560/*.h)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -Iports/mega2560 \
		-o $@ tools/drivers_host.c ports/mega2560/ms5803.c ports/mega2560/mpu9250.c

MEGA_SRC := ports/mega2560/main.c ports/mega2560/hal_mega.c ports/mega2560/ms5803.c \
	ports/mega2560/mpu9250.c ports/mega2560/twi.c
MEGA_FLAGS := -mmcu=atmega2560 -DF_CPU=16000000UL -Os -ffunction-sections -fdata-sections \
	-Wl,--gc-sections -Iports/mega2560
mega2560: $(BUILD)/mega2560/rovfw-mega2560.hex
$(BUILD)/mega2560/rovfw-mega2560.elf: $(CORE) $(CORE_H) $(MEGA_SRC) $(wildcard ports/mega2560/*.h) $(MAVSTAMP)
	@mkdir -p $(dir $@)
	$(AVR_CC) $(STRICT) $(MEGA_FLAGS) $(INC) -o $@ $(MEGA_SRC) $(CORE) -lm
$(BUILD)/mega2560/rovfw-mega2560.hex: $(BUILD)/mega2560/rovfw-mega2560.elf
	$(AVR_OBJCOPY) -O ihex -R .eeprom $< $@
	$(AVR_SIZE) --format=avr --mcu=atmega2560 $< || $(AVR_SIZE) $<

clean:
	rm -rf $(BUILD)
