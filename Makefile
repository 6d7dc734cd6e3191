# Entry points of the repo. Everything runs inside the one environment (ros2_ws/activate),
# set up and built incrementally by ros2_ws/bootstrap.sh.
SHELL := /bin/bash
.SHELLFLAGS := -euo pipefail -c
ACTIVATE := set +u; source ros2_ws/activate; set -u
PYTEST_ARGS ?=

.PHONY: all build demo test bench clean distclean

all: build

build:
	bash ros2_ws/bootstrap.sh

demo: build
	$(ACTIVATE); positioner demo

# pytest's own exit code is kept in ros2_ws/.stamps/pytest-rc (make itself can only say 2)
test: build
	$(ACTIVATE); rc=0; python -m pytest $(PYTEST_ARGS) || rc=$$?; \
	  echo $$rc > ros2_ws/.stamps/pytest-rc; exit $$rc

bench: build
	$(ACTIVATE); if [ -f bench/run.py ]; then python bench/run.py; else python -m bench; fi

# build products only (the venv stays: rebuilding it needs the network)
clean:
	rm -rf ros2_ws/build ros2_ws/install ros2_ws/log ros2_ws/.stamps/build-* runs test-artifacts

distclean: clean
	rm -rf ros2_ws/.venv ros2_ws/.stamps
