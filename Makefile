# polysimp: `make` builds the command-line program, examples, tests and benches into build/.
#   make demo       run the whole pipeline on a generated sample scene (writes build/demo/)
#   make test       build and run every test; ends with "N passed, N failed"
#   make test-asan  the same under AddressSanitizer and UndefinedBehaviorSanitizer
#   make test-valgrind  the same under valgrind (memcheck)
#   make compile-check  the header as C99 (gcc, clang) and C++ (g++, clang++) with -Werror, and
#                   with POLYSIMP_NO_STDIO (gcc, g++)
#   make bench      speed and memory figures (never asserts)
#   make bench-tiles  a generated city of 20 M points in tiles, -j 1 and -j 2 (minutes)
#   make fuzz       short libFuzzer runs of every reader (FUZZ_SECONDS each, default 60)
#   make python     build/libpolysimp.so for the Python binding (examples/python/polysimp.py)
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

.PHONY: all test test-build test-acceptance test-asan test-valgrind compile-check bench bench-tiles demo fuzz soak clean python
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

# The Python binding: the header as a shared library. Never sanitized (Python cannot load an
# ASan library without preloading the runtime) and -ffp-contract=off, which GCC needs for the
# determinism promise, so its results equal the command line's whatever OPT says.
PYLIB := $(BUILD)/libpolysimp.so
python: $(PYLIB)
$(PYLIB): examples/python/libpolysimp.c $(HEADERS)
	@mkdir -p $(dir $@)
	$(CC) $(STRICT) -O2 -g -ffp-contract=off -fPIC -shared $(CPPFLAGS) $< -o $@ $(LDLIBS)
# `make test` (and bench-tiles) build it only where a python3 with NumPy can use it
# (tests/test_python.sh skips otherwise); other goals do not pay for looking.
ifneq ($(filter test test-build bench-tiles,$(MAKECMDGOALS)),)
HAVE_NUMPY := $(shell for p in python3 /usr/bin/python3; do $$p -c 'import importlib.util as u, sys; sys.exit(u.find_spec("numpy") is None)' >/dev/null 2>&1 && { echo 1; break; }; done)
endif
TEST_PY := $(if $(HAVE_NUMPY),$(PYLIB))

# Builds with one job per processor (each test compiles the whole header), then runs the tests,
# the longest scripts first: tests/run.sh runs them side by side (one per processor).
NPROC := $(shell nproc 2>/dev/null || echo 1)
test:
	@$(MAKE) --no-print-directory -j$(NPROC) test-build
	@sh tests/run.sh "sh tests/test_determinism.sh $(BUILD)" "sh tests/test_python.sh $(BUILD)" $(TESTS) \
	    "sh tests/test_cli.sh $(BUILD)" "sh tests/test_tiles_cli.sh $(BUILD)"

test-build: $(TESTS) $(BUILD)/polysimp $(BUILD)/make_scene $(BUILD)/tests/reconstruct_driver $(TEST_PY)

# The acceptance tests of issue targets not met yet (ACCEPT in tests/test.h): expected to fail
# until those issues are resolved; not part of `make test` or CI.
test-acceptance: $(TESTS)
	@PSIMP_ACCEPTANCE=1 sh tests/run.sh $(TESTS)

test-asan:
	$(MAKE) BUILD=build/asan OPT="-O1 -g -fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer" test

test-valgrind: $(TESTS)
	@PSIMP_TEST_TIMEOUT=0 sh tests/run.sh --wrap "valgrind -q --error-exitcode=99 --leak-check=full --errors-for-leak-kinds=definite" $(TESTS)

compile-check: $(HDR_DIR)/polysimp.h
	@mkdir -p $(BUILD)
	@printf '#define POLYSIMP_IMPLEMENTATION\n#include "polysimp.h"\nint main(void){return 0;}\n' > $(BUILD)/cc_check.c
	gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	clang -std=c99 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	g++ -x c++ -std=c++11 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	clang++ -x c++ -std=c++11 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check.c -o $(BUILD)/cc_check.o
	@printf '#define POLYSIMP_NO_STDIO\n#define POLYSIMP_IMPLEMENTATION\n#include "polysimp.h"\nint main(void){return 0;}\n' > $(BUILD)/cc_check_nostdio.c
	gcc -std=c99 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check_nostdio.c -o $(BUILD)/cc_check.o
	g++ -x c++ -std=c++11 -Wall -Wextra -Wpedantic -Werror -I$(HDR_DIR) -c $(BUILD)/cc_check_nostdio.c -o $(BUILD)/cc_check.o

bench: $(BENCHES)
	@for b in $(BENCHES); do echo "== $$b"; $$b || exit 1; done

# A generated city in tiles (bench/bench_tiles.sh: BENCH_TILES_POINTS, default 20 M points):
# tiling, reconstruct-tiles at -j 1 and -j 2, peak memory per worker. Minutes; never in `make test`.
bench-tiles: $(BUILD)/polysimp $(BUILD)/make_scene $(TEST_PY)
	@sh bench/bench_tiles.sh $(BUILD)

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
