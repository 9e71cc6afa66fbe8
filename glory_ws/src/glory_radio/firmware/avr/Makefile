# Glory robot firmware (ATmega328P, 16 MHz) and its simulator harness (simavr).
# Called by the top-level `make firmware`; needs gcc-avr, avr-libc (and simavr,
# libsimavr-dev for the harness): apt-get install gcc-avr avr-libc simavr libsimavr-dev
OUT ?= ../../../../../build/firmware
STEP_RATE ?= 100
MCU := atmega328p
CC := avr-gcc
CFLAGS := -mmcu=$(MCU) -DF_CPU=16000000UL -DGLORY_STEP_RATE=$(STEP_RATE) -DGRX2_MAX_QUEUE=32u \
	-DGRX2_COUNT_T=uint32_t -Os -mcall-prologues -mrelax -fno-inline-small-functions -std=gnu99 -Wall -Wextra -Werror -ffunction-sections -fdata-sections -I. -I..
LDFLAGS := -Wl,--gc-sections
NAME := glory_avr$(if $(filter 100,$(STEP_RATE)),,_$(STEP_RATE))
ELF := $(OUT)/$(NAME).elf
SRCS := main.c ds3231.c nvring.c ../glory_rx2.c ../grx2_blake2s.c
HDRS := $(wildcard *.h) ../glory_rx2.h

.PHONY: all hil
all: $(ELF) $(OUT)/$(NAME).hex

$(ELF): $(SRCS) $(HDRS) Makefile
	@mkdir -p $(OUT)
	$(CC) $(CFLAGS) -include avr_hooks.h $(SRCS) $(LDFLAGS) -o $@

$(OUT)/$(NAME).hex: $(ELF)
	avr-objcopy -O ihex -R .eeprom $< $@

hil: $(OUT)/glory_hil
$(OUT)/glory_hil: sim/glory_hil.c Makefile
	@mkdir -p $(OUT)
	gcc -O2 -std=gnu99 -Wall -Wextra -Werror -I/usr/include/simavr $< -o $@ -lsimavr
