# Benchmarks: each measures our code and the anchor it names side by side, on the same input, and
# prints the ratio. Run them with `make bench` (not part of `make test`).
find_package(benchmark REQUIRED)

# One block per benchmark.
