# pivot_feeder_ws: the two commands are `make demo` and `make test`; both set up first.
.PHONY: setup demo test bench clean

setup:
	@bash scripts/setup.sh

demo: setup
	@bash scripts/demo.sh

test: setup
	@bash scripts/run_tests.sh

bench: setup
	@bash scripts/bench.sh

clean:
	rm -rf build install log log_colcon_build.txt out
