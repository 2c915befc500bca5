# polysimp: `make` builds the command-line program, examples, tests and benches into build/.
#   make demo       run the whole pipeline on a generated sample scene (writes build/demo/)
#   make test       build and run every test; ends with "N passed, N failed"
#   make test-asan  the same under AddressSanitizer and UndefinedBehaviorSanitizer
#   make test-valgrind  the same under valgrind (memcheck)
#   make compile-check  the header as C99 (gcc, clang) and C++ (g++, clang++) with -Werror
#   make bench      speed and memory figures (never asserts)
#   make fuzz       short libFuzzer runs of every reader (FUZZ_SECONDS each, default 60)
#   make soak       randomized pipelines for SOAK_SECONDS (default 600): validity, determinism
CC      ?= cc
STRICT  = -std=c99 -Wall -Wextra -Wpedantic -Werror
OPT     ?= -O2 -g
BUILD   ?= build
HDR_DIR ?= .
CPPFLAGS += -I$(HDR_DIR) -Itests
LDLIBS  = -lm
FUZZ_SECONDS ?= 60
SOAK_SECONDS ?= 600

CLI_SRC   := examples/polysimp.c $(sort $(wildcard examples/polysimp_*.c))
EX_SRC    := $(filter-out $(CLI_SRC),$(sort $(wildcard examples/*.c)))
TEST_SRC  := $(sort $(wildcard tests/test_*.c))
CXX     ?= c++
BENCH_SRC := $(sort $(wildcard bench/*.c))
EXAMPLES  := $(patsubst examples/%.c,$(BUILD)/%,$(EX_SRC))
TESTS     := $(patsubst tests/%.c,$(BUILD)/tests/%,$(TEST_SRC)) $(BUILD)/tests/test_build_cpp
BENCHES   := $(patsubst bench/%.c,$(BUILD)/bench/%,$(BENCH_SRC))
HEADERS   := $(HDR_DIR)/polysimp.h $(wildcard tests/*.h examples/*.h bench/*.h)

.PHONY: all test test-acceptance test-asan test-valgrind compile-check bench demo fuzz soak clean
all: $(BUILD)/polysimp $(EXAMPLES) $(TESTS) $(BENCHES)


$(BUILD)/polysimp: $(CLI_SRC) $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -Iexamples $(CLI_SRC) -o $@ $(LDLIBS)
$(BUILD)/%: examples/%.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -Iexamples $< -o $@ $(LDLIBS)
$(BUILD)/tests/%: tests/%.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) -Iexamples $< -o $@ $(LDLIBS)
# multi-file and C++ build tests
$(BUILD)/tests/test_link: tests/test_link.c tests/link_impl.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) tests/test_link.c tests/link_impl.c -o $@ $(LDLIBS)
$(BUILD)/tests/test_static: tests/test_static.c tests/static_other.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) $(OPT) $(CPPFLAGS) tests/test_static.c tests/static_other.c -o $@ $(LDLIBS)
$(BUILD)/tests/test_build_cpp: tests/test_build_cpp.cpp $(HEADERS)
	@mkdir -p $(dir $@)
	$(CXX) -std=c++11 -Wall -Wextra -Wpedantic -Werror $(OPT) $(CPPFLAGS) $< -o $@ $(LDLIBS)
$(BUILD)/bench/%: bench/%.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O2 -g $(CPPFLAGS) -Iexamples $< -o $@ $(LDLIBS)

test: $(TESTS) $(BUILD)/polysimp $(BUILD)/make_scene
	@sh tests/run.sh $(TESTS) "sh tests/test_cli.sh $(BUILD)" "sh tests/test_determinism.sh $(BUILD)"

# The acceptance tests of issue targets not met yet (ACCEPT in tests/test.h): expected to fail
# until those issues are resolved; not part of `make test` or CI.
test-acceptance: $(TESTS)
	@PSIMP_ACCEPTANCE=1 sh tests/run.sh $(TESTS)

test-asan:
	$(MAKE) BUILD=build/asan OPT="-O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer" test

test-valgrind: $(TESTS)
	@sh tests/run.sh --wrap "valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite" $(TESTS)

compile-check: $(HDR_DIR)/polysimp.h
	@mkdir -p $(BUILD)
	@printf '#define POLYSIMP_IMPLEMENTATION\n#include "polysimp.h"\nint main(void){return 0;}\n' > $(BUILD)/cc_check.c
	gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	clang -std=c99 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	g++ -x c++ -std=c++11 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	clang++ -x c++ -std=c++11 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o

bench: $(BENCHES)
	@for b in $(BENCHES); do echo "== $$b"; $$b || exit 1; done

# The whole pipeline on a generated airborne tile (no data needed): a town on rolling terrain
# with trees, hedges, cars, row houses and a canal, as LAS with classes and returns; then the
# same without the classes; then the stages alone on a scene of buildings.
demo: $(BUILD)/polysimp $(BUILD)/make_scene
	@mkdir -p $(BUILD)/demo
	$(BUILD)/make_scene $(BUILD)/demo/town.las --scene town --seed 7
	$(BUILD)/polysimp reconstruct $(BUILD)/demo/town.las -o $(BUILD)/demo/town.obj --svg $(BUILD)/demo/town --stats
	$(BUILD)/polysimp reconstruct $(BUILD)/demo/town.las -o $(BUILD)/demo/town.city.json --no-classes --stats --quiet
	$(BUILD)/polysimp ground $(BUILD)/demo/town.las -o $(BUILD)/demo/town_ground.ply --no-classes --stats --quiet
	$(BUILD)/make_scene $(BUILD)/demo/scene.ply --seed 7 --buildings 6
	$(BUILD)/polysimp reconstruct $(BUILD)/demo/scene.ply -o $(BUILD)/demo/city.obj --svg $(BUILD)/demo/city --stats --quiet
	$(BUILD)/polysimp segments $(BUILD)/demo/scene.ply -o $(BUILD)/demo/segments.txt --svg $(BUILD)/demo/segments.svg --stats
	$(BUILD)/polysimp partition $(BUILD)/demo/segments.txt -o $(BUILD)/demo/partition.svg --svg-steps $(BUILD)/demo/step --stats --quiet
	@echo "demo: wrote $(BUILD)/demo/town.obj, town.city.json, town_mesh.svg, town_ground.ply, city.obj, city_mesh.svg, partition.svg"

fuzz:
	sh tests/fuzz/run.sh $(FUZZ_SECONDS)

# Not part of `make test`: tests/soak.c for SOAK_SECONDS; prints the seed of any failure.
soak: $(BUILD)/tests/soak
	SOAK_SECONDS=$(SOAK_SECONDS) $(BUILD)/tests/soak

clean:
	rm -rf build
