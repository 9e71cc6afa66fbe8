#!/usr/bin/env bash
# Flash, RAM and EEPROM use of a Glory firmware ELF (called by `make firmware`).
set -euo pipefail
elf=$1
read -r text data bss < <(avr-size -A "$elf" | awk '$1==".text"{t=$2} $1==".data"{d=$2} $1==".bss"{b=$2} END{print t+0, d+0, b+0}')
flash=$((text + data))
ram=$((data + bss))
ok() { if [ "$1" -le "$2" ]; then echo ok; else echo OVER; fi; }
echo "firmware: $elf (ATmega328P, 16 MHz)"
echo "  flash  $flash B of 32768 (.text $text + .data $data; target <= 24576: $(ok $flash 24576))"
echo "  RAM    $ram B static of 2048 (.data $data + .bss $bss); the stack comes on top, measured"
echo "         in the simulator (test_firmware_avr.py, bench/bench_firmware.py; target <= 1536 in all)"
echo "  EEPROM 656 B of 1024: the counter ring 640 B (64 cells of 10) + the link key 16 B at 1008"
echo "         (written by the firmware and by avrdude at provisioning; none in the ELF)"
