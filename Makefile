# multimesh: the commands a user or CI runs. Everything installs what is missing first.
BUILD ?= build
ASAN_BUILD ?= build-asan
FUZZ_BUILD ?= build-fuzz
TSAN_BUILD ?= build-tsan
# The tests of the parts that run on several threads: fusion, meshing, deformation, registration,
# rendering (TBB), and the data layer's frame prefetcher (its own decoding threads).
TSAN_TESTS ?= test_tsdf test_meshing test_deform test_registration test_render test_data
# Of the pipeline's tests, the fusion loop's (sub-maps meshed in a task beside fusion).
TSAN_PIPELINE_FILTER ?= Stages.SubmapsMeshed*:FusionLoop.Counts*
FUZZ_SECONDS ?= 20
# A CI input that runs longer than this (seconds) is reported as a hang. libFuzzer's default of 1 s
# is the machine's load as often as the reader's: inputs that took 5-13 s of wall time on a loaded
# machine took 0.35-0.44 s of CPU (docs/reliability.md). A real hang still ends the run.
FUZZ_HANG_SECONDS ?= 10
JOBS ?= $(shell nproc)
DATA ?= ../shared/data

.PHONY: all deps build install test test-asan test-tsan test-faults fuzz fuzz-ci demo bench format tidy clean

all: build

deps:
	bash scripts/install-deps.sh

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j $(JOBS)

# The executable, the stage libraries, their headers and the CMake package (docs/library.md).
PREFIX ?= /usr/local
install: build
	cmake --install $(BUILD) --prefix $(PREFIX)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# The same tests under AddressSanitizer and UndefinedBehaviorSanitizer, assertions on. -Og -g1
# (line tables): instrumented OpenVDB and Ceres templates at -O2 -g took 27 min to build on 2
# cores, about twice as long; reports still name file and line.
ASAN_FLAGS ?= -Og -g1
test-asan: deps
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" -DCMAKE_C_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" \
	  -DMULTIMESH_SANITIZE=ON -DMULTIMESH_BUILD_BENCH=OFF
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=0 ctest --test-dir $(ASAN_BUILD) --output-on-failure -j $(JOBS) -LE slow

# The multi-threaded parts' tests under ThreadSanitizer, with a libtbb built with TSan too
# (scripts/tsan_tbb.sh: Debian's is not instrumented); tests/tsan.supp says what is suppressed and
# why (third-party libraries only).
test-tsan: deps
	bash scripts/install-deps.sh --tsan
	cmake -S . -B $(TSAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo \
	  -DCMAKE_CXX_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" -DCMAKE_C_FLAGS_RELWITHDEBINFO="$(ASAN_FLAGS)" \
	  -DMULTIMESH_TSAN=ON -DMULTIMESH_BUILD_BENCH=OFF
	cmake --build $(TSAN_BUILD) -j $(JOBS) --target $(TSAN_TESTS) test_pipeline_stages
	tbb=$$(bash scripts/tsan_tbb.sh $(TSAN_BUILD)/tbb) && for t in $(TSAN_TESTS) test_pipeline_stages; do \
	  filter=$$([ $$t = test_pipeline_stages ] && echo "$(TSAN_PIPELINE_FILTER)" || echo "*"); \
	  LD_LIBRARY_PATH=$$tbb TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$(CURDIR)/tests/tsan.supp" \
	    $(TSAN_BUILD)/tests/$$t --gtest_brief=1 --gtest_filter="$$filter" || exit 1; \
	done

# Runs killed at 20 moments, a full disk, an unwritable OUT (scripts/fault_test.sh).
test-faults: build
	bash scripts/fault_test.sh $(BUILD)

# libFuzzer harnesses of every reader of outside data, in a clang tree of their own (fuzz/).
fuzz: deps
	bash scripts/install-deps.sh --fuzz
	CC=clang CXX=clang++ cmake -S . -B $(FUZZ_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMULTIMESH_FUZZ=ON
	cmake --build $(FUZZ_BUILD) -j $(JOBS) --target fuzz

# What CI runs: the harnesses built, then each fuzzed for $(FUZZ_SECONDS) s, one per core.
fuzz-ci: fuzz
	FUZZ_JOBS=$(JOBS) FUZZ_TIMEOUT=$(FUZZ_HANG_SECONDS) bash scripts/fuzz.sh $(FUZZ_SECONDS) $(FUZZ_BUILD)

demo: build
	bash scripts/demo.sh $(BUILD)/app/multimesh

bench: deps
	bash scripts/install-deps.sh --bench
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j $(JOBS)
	bash scripts/bench.sh $(BUILD)

format:
	find app data tsdf meshing deform pgo registration odometry loops render synth pipeline bag grid report tests bench -name '*.cpp' -o -name '*.h' | xargs clang-format -i

tidy: build
	find app data tsdf meshing deform pgo registration odometry loops render synth pipeline bag grid report mpi -name '*.cpp' | xargs clang-tidy -p $(BUILD) --quiet

clean:
	rm -rf $(BUILD) $(ASAN_BUILD) $(FUZZ_BUILD) $(TSAN_BUILD)
