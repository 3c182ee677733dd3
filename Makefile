# pivot_feeder_ws: the two commands are `make demo` and `make test`; both set up first.
# `make test-fast`: the unit tests only (no DDS graph, no whole-cell or long physics runs).
.PHONY: setup demo test test-fast bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	@bash scripts/run_tests.sh

test-fast: setup
	@bash scripts/run_tests.sh --fast

bench: setup
	@bash scripts/bench.sh

clean:
	rm -rf build install log log_colcon_build.txt out
