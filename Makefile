# The two commands of the README:
#   make demo   set up .venv/ and render the bear (out/bear.png, out/bear.blend)
#   make test   set up both Blender lines and run the whole suite on each
# LINE=4.5 selects the 4.5 LTS line (.venv-4.5/) for demo, build, install and bench.
LINE ?= 5.0
LINES ?= 5.0 4.5
DEMO_ARGS ?=
TESTS ?= tests
USER_DIR ?= out/blender-user

.PHONY: demo test test-5.0 test-4.5 build install bench probes clean

demo:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python scripts/demo.py $(DEMO_ARGS)

test:
	@set -e; for line in $(LINES); do $(MAKE) --no-print-directory test-$$line; done

test-5.0 test-4.5:
	@line=$(@:test-%=%); venv=$$(scripts/setup.sh $$line) && echo "== Blender $$line ==" && $$venv/bin/python -m pytest -q $(TESTS)

build:
	@scripts/build.sh $(LINE)

install:
	@venv=$$(scripts/setup.sh $(LINE)) && zip=$$(scripts/build.sh $(LINE) | tail -n 1) && \
		BLENDER_USER_RESOURCES="$(USER_DIR)" $$venv/bin/python scripts/install.py "$$zip"

bench:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python -m benchmarks.furgen_speed && $$venv/bin/python benchmarks/geometry_speed.py

probes:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python scripts/probes.py

clean:
	rm -rf dist out .pytest_cache
