# Builds the example controller (controller.c) with the generated C of one model.
#   make                 build $(BUILD)/controller
#   make run             build and run it
#   make clean           remove what this Makefile built (the program and its objects), nothing else
#   make GENERATED=DIR   another generated folder (`dyncodegen generate <recipe> --out DIR`; its functions
#                        carry the recipe's name, so controller.c must call those)
#   make BUILD=DIR       objects and program in DIR (created if missing) instead of here
#   CC, CFLAGS, LDFLAGS, LDLIBS as usual (make's default CC is cc)
# The generated code compiles warning-free under the CFLAGS below (tests/codegen/test_example_c.py builds
# with them), so -Werror stays.

GENERATED ?= ../../generated/fivebar
BUILD     ?= .
CFLAGS    ?= -std=c99 -O2 -Wall -Wextra -Werror
LDLIBS    += -lm

MODEL_SRC := $(wildcard $(GENERATED)/*.c)
MODEL_HDR := $(wildcard $(GENERATED)/*.h)
OBJ       := $(BUILD)/controller.o $(patsubst $(GENERATED)/%.c,$(BUILD)/%.o,$(MODEL_SRC))
PROGRAM   := $(BUILD)/controller

ifeq ($(MODEL_SRC),)
ifneq ($(MAKECMDGOALS),clean)
$(error no generated C in $(GENERATED): run `dyncodegen generate <recipe> --out $(GENERATED)`)
endif
endif

.PHONY: all run clean

all: $(PROGRAM)

run: $(PROGRAM)
	$(PROGRAM)

$(PROGRAM): $(OBJ)
	$(CC) $(CFLAGS) $(LDFLAGS) $(OBJ) -o $@ $(LDLIBS)

$(BUILD)/controller.o: controller.c $(MODEL_HDR) | $(BUILD)
	$(CC) $(CFLAGS) -I$(GENERATED) -c controller.c -o $@

$(BUILD)/%.o: $(GENERATED)/%.c $(MODEL_HDR) | $(BUILD)
	$(CC) $(CFLAGS) -I$(GENERATED) -c $< -o $@

$(BUILD):
	mkdir -p $@

clean:
	rm -f $(PROGRAM) $(OBJ)
