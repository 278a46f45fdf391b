# graspkit: setup is idempotent; test/demo/bench run setup first.
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(PY) -m pip
TORCH_PIN := torch==2.13.0
STAMP := $(VENV)/.installed

.PHONY: setup test demo bench clean-cache objects

setup: $(STAMP)

$(STAMP): pyproject.toml Makefile
	@if ! ldconfig -p 2>/dev/null | grep -q 'libusb-1.0.so'; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing libusb-1.0-0 (needed by open3d)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libusb-1.0-0; \
	  else \
	    echo "warning: libusb-1.0-0 is missing and we are not root; open3d will not import" >&2; \
	  fi; \
	fi
	@if ! [ -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing chromium (the browser of the annotator's end-to-end test)"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium; \
	  else \
	    echo "warning: /usr/bin/chromium is missing and we are not root; tests/graspkit/test_annotate_browser.py will fail (apt-get install chromium)" >&2; \
	  fi; \
	fi
	@[ -x $(PY) ] || python3 -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	$(PIP) install -q $(TORCH_PIN)
	$(PIP) install -q -e '.[dev]'
	@touch $(STAMP)

test: setup
	MUJOCO_GL=egl $(PY) -m pytest -q tests

demo: setup
	MUJOCO_GL=egl $(VENV)/bin/graspkit demo

bench: setup
	@for b in benchmarks/bench_*.py; do echo "== $$b"; MUJOCO_GL=egl $(PY) $$b || exit 1; done

objects: setup
	$(PY) scripts/make_objects.py --out data/objects
