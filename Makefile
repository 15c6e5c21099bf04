# The two commands of the README:
#   make demo   set up .venv/ and render the bear (out/bear.png, out/bear.blend)
#   make test   set up both Blender lines and run the whole suite on each
LINES ?= 5.0 4.5
DEMO_ARGS ?=

.PHONY: demo test test-5.0 test-4.5 build bench clean

demo:
	@venv=$$(scripts/setup.sh 5.0) && $$venv/bin/python scripts/demo.py $(DEMO_ARGS)

test:
	@set -e; for line in $(LINES); do $(MAKE) --no-print-directory test-$$line; done

test-5.0 test-4.5:
	@line=$(@:test-%=%); venv=$$(scripts/setup.sh $$line) && echo "== Blender $$line ==" && $$venv/bin/python -m pytest -q tests

build:
	@scripts/build.sh 5.0

bench:
	@venv=$$(scripts/setup.sh 5.0) && $$venv/bin/python -m benchmarks.furgen_speed && $$venv/bin/python benchmarks/geometry_speed.py

clean:
	rm -rf dist out .pytest_cache
