# The two commands of the README:
#   make demo   set up .venv/ and render the bear (out/bear.png, out/bear.blend)
#   make test   set up both Blender lines and run the whole suite on each, the two at once
#               (logs in out/test-<line>.log; TESTS= narrows the selection)
# LINE=4.5 selects the 4.5 LTS line (.venv-4.5/) for demo, build, install, bench and probes.
LINE ?= 5.0
LINES ?= 5.0 4.5
DEMO_ARGS ?=
TESTS ?= tests
PROBES ?=
USER_DIR ?= out/blender-user

.PHONY: demo test test-5.0 test-4.5 build install bench probes clean

demo:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python scripts/demo.py $(DEMO_ARGS)

test:
	@TESTS="$(TESTS)" scripts/test.sh $(LINES)

test-5.0 test-4.5:
	@TESTS="$(TESTS)" scripts/test.sh $(@:test-%=%)

build:
	@scripts/build.sh $(LINE)

install:
	@venv=$$(scripts/setup.sh $(LINE)) && zip=$$(scripts/build.sh $(LINE) | tail -n 1) && \
		BLENDER_USER_RESOURCES="$(USER_DIR)" $$venv/bin/python scripts/install.py "$$zip"

bench:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python -m benchmarks.furgen_speed && $$venv/bin/python -m benchmarks.geometry_speed

probes:
	@venv=$$(scripts/setup.sh $(LINE)) && $$venv/bin/python scripts/probes.py "$(PROBES)"

clean:
	rm -rf dist out .pytest_cache
