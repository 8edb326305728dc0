# `make run` and `make test` set everything up on a fresh machine and are idempotent:
# the virtual environment is made once, and reinstalled only when pyproject.toml changes.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
# Mitsuba's LLVM variants need Debian's libllvm19 (LLVM 14 and 15 crash Dr.Jit).
LIBLLVM ?= /usr/lib/x86_64-linux-gnu/libLLVM.so.19.1
export DRJIT_LIBLLVM_PATH ?= $(LIBLLVM)
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: setup test-setup run test test-all lint pytest jstest bench bench-peers clean \
	cluster-setup test-cluster cluster

# The browser tests drive Debian's Chromium (Playwright cannot download its own here).
CHROMIUM ?= /usr/bin/chromium
NODE ?= $(shell command -v node || echo /usr/bin/node)
NPM ?= $(shell command -v npm || echo /usr/bin/npm)

# The synchronous client is made from the asynchronous one (never edited, not in git).
SYNC_CLIENT := clients/arcball_client/_client.py
$(SYNC_CLIENT): clients/arcball_client/_async.py clients/arcball_client/_build/make_sync.py
	$(PYTHON) clients/arcball_client/_build/make_sync.py

# Where PYTHONDONTWRITEBYTECODE is set (this VM, CI, many containers) Python writes no
# bytecode, so every process, each server and worker the tests start among them, would compile
# the package's modules again: about 0.3 s of a CPU for the render command alone. They are
# compiled here instead, as pip compiles what it installs (the modules already compiled are
# skipped).
setup: $(STAMP) $(LIBLLVM) $(SYNC_CLIENT)
	$(BIN)/python -m compileall -q service clients/arcball_client
test-setup: setup $(CHROMIUM) $(NODE) $(PG_CTL)

# System packages, installed once (as root, or through sudo when not root).
SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)
$(LIBLLVM):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq libllvm19

# The tests start PostgreSQL servers of their own from Debian's binaries (initdb, pg_ctl).
PG_BIN ?= $(lastword $(sort $(wildcard /usr/lib/postgresql/*/bin)))
PG_CTL := $(if $(PG_BIN),$(PG_BIN)/pg_ctl,/usr/lib/postgresql/15/bin/pg_ctl)
$(PG_CTL):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq postgresql

$(CHROMIUM):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq chromium

$(NODE):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq nodejs

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@

run: setup
	$(BIN)/arcball-render serve --host 127.0.0.1 --port 8000 --data-dir data

# The page's JavaScript is checked as the Python is: eslint, and tsc over its JSDoc types.
WEB := clients/web
WEB_TOOLS := $(WEB)/node_modules/.installed
$(NPM):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq npm

$(WEB_TOOLS): $(WEB)/package.json | $(NODE) $(NPM)
	cd $(WEB) && npm install --no-audit --no-fund --silent
	touch $@

lint: setup $(WEB_TOOLS)
	$(BIN)/ruff check service tests benchmarks examples scenes clients docs
	$(BIN)/ruff format --check service tests benchmarks examples scenes clients docs
	$(BIN)/mypy
	$(WEB)/node_modules/.bin/eslint --config $(WEB)/eslint.config.js $(WEB) tests/js
	$(WEB)/node_modules/.bin/tsc -p $(WEB)/jsconfig.json

pytest: test-setup
	CHROMIUM=$(CHROMIUM) $(BIN)/pytest -m "not slow and not cluster"

# Every test, the slow tier too (the 2 000-frame memory bound), and the cluster bed.
test-all: lint jstest test-setup cluster-setup
	CHROMIUM=$(CHROMIUM) $(BIN)/pytest

# The bed of separate hosts (network namespaces; root): PostgreSQL, a real S3 gateway
# (versitygw, built from the Go module proxy), a scheduler, two API nodes and two workers.
GO ?= $(shell command -v go || echo /usr/local/go/bin/go)
VERSITYGW := .tools/bin/versitygw
VERSITYGW_VERSION := v1.8.0
$(VERSITYGW):
	command -v $(GO) >/dev/null || { $(SUDO) apt-get update -qq && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq golang-go; }
	GOBIN=$(abspath .tools/bin) GOTOOLCHAIN=auto $(GO) install github.com/versity/versitygw/cmd/versitygw@$(VERSITYGW_VERSION)

IPROUTE := /usr/sbin/ip
$(IPROUTE):
	$(SUDO) apt-get update -qq
	DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq iproute2

cluster-setup: test-setup $(VERSITYGW) $(IPROUTE)

test-cluster: cluster-setup
	$(BIN)/pytest -m cluster tests/cluster

# The bed, up for a person to try, until Ctrl-C.
cluster: cluster-setup
	$(BIN)/python -m tests.cluster

# The web page's arcball against the vectors the Python suite checks.
jstest: test-setup
	$(NODE) --test tests/js/*.test.mjs

test: lint jstest pytest

bench: test-setup
	$(BIN)/python -m benchmarks.bench_rotation
	$(BIN)/python -m benchmarks.bench_usd
	$(BIN)/python -m benchmarks.bench_render
	$(BIN)/python -m benchmarks.bench_frameloop
	$(BIN)/python -m benchmarks.bench_moving
	$(BIN)/python -m benchmarks.bench_fireflies
	$(BIN)/python -m benchmarks.bench_noise
	$(BIN)/python -m benchmarks.bench_samplers
	$(BIN)/python -m benchmarks.bench_filters
	$(BIN)/python -m benchmarks.bench_service
	$(BIN)/python -m benchmarks.bench_startup
	$(BIN)/python -m benchmarks.bench_load
	$(BIN)/python -m benchmarks.bench_scale
	$(BIN)/python -m benchmarks.bench_catalogue
	$(BIN)/python -m benchmarks.bench_bigmesh
	CHROMIUM=$(CHROMIUM) $(BIN)/python -m benchmarks.bench_web

# Blender Cycles as the measured peer. Its bpy wheel (about 370 MB) lives in an environment
# of its own, never in the project's.
PEERS := .venv-peers
BPY := bpy==5.0.1
$(PEERS)/.installed:
	$(PYTHON) -m venv $(PEERS)
	$(PEERS)/bin/python -m pip install --quiet '$(BPY)'
	touch $@

bench-peers: setup $(PEERS)/.installed
	$(BIN)/python -m benchmarks.bench_peers --blender-python $(PEERS)/bin/python

clean:
	rm -rf $(VENV) $(PEERS) .tools .pytest_cache .mypy_cache .ruff_cache .hypothesis $(WEB)/node_modules
