# multimesh: the commands a user or CI runs. Everything installs what is missing first.
BUILD ?= build
ASAN_BUILD ?= build-asan
JOBS ?= $(shell nproc)
DATA ?= ../shared/data

.PHONY: all deps build test test-asan demo bench format tidy clean

all: build

deps:
	bash scripts/install-deps.sh

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j $(JOBS)

test: build
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)

# The same tests under AddressSanitizer and UndefinedBehaviorSanitizer (Debug-optimised build).
test-asan: deps
	cmake -S . -B $(ASAN_BUILD) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMULTIMESH_SANITIZE=ON -DMULTIMESH_BUILD_BENCH=OFF
	cmake --build $(ASAN_BUILD) -j $(JOBS)
	ASAN_OPTIONS=detect_leaks=0 ctest --test-dir $(ASAN_BUILD) --output-on-failure -j $(JOBS) -LE slow

demo: build
	bash scripts/demo.sh $(BUILD)/app/multimesh

bench: deps
	bash scripts/install-deps.sh --bench
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j $(JOBS)
	bash scripts/bench.sh $(BUILD)

format:
	find app data tsdf meshing deform pgo registration render synth pipeline tests bench -name '*.cpp' -o -name '*.h' | xargs clang-format -i

tidy: build
	find app data tsdf meshing deform pgo registration render synth pipeline -name '*.cpp' | xargs clang-tidy -p $(BUILD) --quiet

clean:
	rm -rf $(BUILD) $(ASAN_BUILD)
