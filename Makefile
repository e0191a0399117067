# BabbleLab: two commands on a fresh machine (see README "Quick start").
#   make run    install everything into .venv, build the web app, run the demo
#   make test   install what the tests need (chromium, PostgreSQL) and run every test

PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
WEB_STAMP := web/node_modules/.installed
APP := src/babblelab/server/static/app/index.html
POSTGRES_URL_FILE := var/postgres-url

.PHONY: run test install web wheel demo test-python test-web system-deps postgres bench clean docs reachy reachy-system-deps reachy2 lint lint-python

run: install web
	$(BIN)/babblelab demo

install: $(STAMP)

# scripts/install-locked.sh installs a lock from a wheel cache outside the clone (~/.cache/babblelab/wheels),
# fetching only what the cache lacks; it installs the lock's pinned pip first (--build-constraint,
# the pinned build tools, needs pip >= 25.3).
INSTALL_LOCKED := sh scripts/install-locked.sh
$(STAMP): requirements.lock requirements-build.lock pyproject.toml scripts/install-locked.sh
	$(PYTHON) -m venv $(VENV)
	$(INSTALL_LOCKED) $(VENV) requirements.lock requirements-build.lock
	@# No build isolation: the build uses the setuptools and wheel pinned in requirements.lock, not the newest ones.
	$(BIN)/pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	@# The batch engine's compiled rules build on first use (about 5 s of CPU) and are cached in
	@# the venv: build them here, so the first long simulation is not the one that waits.
	$(BIN)/python -m babblelab.simulate.warm
	touch $@

$(WEB_STAMP): web/package.json web/package-lock.json
	cd web && npm ci --no-audit --no-fund --loglevel=error
	touch $@

web: $(WEB_STAMP)
	cd web && npm run build

# A wheel that carries the built web app: `pip install dist/babblelab-*.whl` needs no Node.
wheel: install web
	rm -rf dist
	$(BIN)/python -m build --wheel --no-isolation --outdir dist .

# Debian's packages the tests use: chromium for the end-to-end tests (never a downloaded
# browser), nginx for the reverse-proxy test, systemd-analyze for the service units.
SYSTEM_PACKAGES := chromium:chromium nginx:nginx-light systemd-analyze:systemd openssl:openssl
system-deps:
	@missing=""; for pair in $(SYSTEM_PACKAGES); do command -v $${pair%%:*} >/dev/null 2>&1 || missing="$$missing $${pair#*:}"; done; \
	if [ -n "$$missing" ]; then sh scripts/apt-install.sh $$missing; fi

# The Reachy Mini SDK in its own environment (it pins numpy, protobuf and mujoco of its own).
# Its PyGObject and pycairo build from source (a C compiler, pkg-config) against these Debian packages; unshare and ip
# put the simulated daemon in a private network namespace. Their build tools are pinned in
# requirements-build.lock. Built wheels are kept in the wheel cache, so a second install builds nothing.
REACHY_VENV := .venv-reachy
REACHY_STAMP := $(REACHY_VENV)/.installed
REACHY_DEBIAN := gcc pkg-config libcairo2-dev libgirepository1.0-dev gir1.2-gstreamer-1.0 gir1.2-gst-plugins-base-1.0 \
	gstreamer1.0-plugins-base gstreamer1.0-plugins-good iproute2 util-linux
reachy: $(REACHY_STAMP)

reachy-system-deps:
	@sh scripts/apt-install.sh $(REACHY_DEBIAN)

$(REACHY_STAMP): requirements-reachy.lock requirements-build.lock scripts/install-locked.sh
	$(MAKE) --no-print-directory reachy-system-deps
	$(PYTHON) -m venv $(REACHY_VENV)
	$(INSTALL_LOCKED) $(REACHY_VENV) requirements-reachy.lock requirements-build.lock
	touch $@

# The Reachy 2 SDK in its own environment (it needs numpy < 2.3 and protobuf <= 6.32). Every
# package is a ready-made wheel (nothing builds); they are kept in the wheel cache, so a second
# install downloads nothing.
REACHY2_VENV := .venv-reachy2
REACHY2_STAMP := $(REACHY2_VENV)/.installed
reachy2: $(REACHY2_STAMP)

$(REACHY2_STAMP): requirements-reachy2.lock scripts/install-locked.sh
	$(PYTHON) -m venv $(REACHY2_VENV)
	$(INSTALL_LOCKED) $(REACHY2_VENV) requirements-reachy2.lock
	touch $@

postgres:
	@mkdir -p var
	sh scripts/ci-postgres.sh | tail -n 1 > $(POSTGRES_URL_FILE)

# ruff and mypy (strict for mind/ and session/, see pyproject.toml); tsc --noEmit (strict, see
# web/tsconfig.json) runs in the web build, which `make test` needs anyway.
lint-python: install
	$(BIN)/ruff check src bench tests
	$(BIN)/mypy

test-web: $(WEB_STAMP)
	cd web && npm test --silent

lint: lint-python $(WEB_STAMP)
	cd web && npm run typecheck --silent

# Most tests mostly wait (on servers, browsers, databases), so they run in TEST_WORKERS processes,
# a file per worker: on 2 cores a fresh clone's took 13 min in two workers, 9.3 min in four (the
# cores busy 55 % of it). The tests marked `timing` measure the clock or a robot's motion and run alone
# afterwards, where the others' load cannot fail them. TEST_WORKERS=0 runs all in one process.
TEST_WORKERS ?= 4
PYTEST := $(BIN)/pytest -q -p no:cacheprovider
# What the tests need is made PREPARE_JOBS at a time (the installs wait on the network and the disk
# as much as they compute); Debian's packages go one apt at a time (scripts/apt-install.sh).
PREPARE_JOBS ?= 3
TEST_NEEDS := install web system-deps postgres reachy reachy2 lint-python test-web
test:
	@$(MAKE) --no-print-directory -j$(PREPARE_JOBS) --output-sync=target $(TEST_NEEDS)
	@export BABBLELAB_TEST_POSTGRES_URL=$$(cat $(POSTGRES_URL_FILE)); \
	$(PYTEST) -n $(TEST_WORKERS) --dist loadfile -m "not timing" --durations=30; parallel=$$?; \
	$(PYTEST) -m timing --durations=10; alone=$$?; \
	test $$parallel -eq 0 && test $$alone -eq 0

# Generated documentation (tests fail when it is stale).
docs: install
	$(BIN)/python -m babblelab.study.reference > docs/study-file.md
	$(BIN)/python -m babblelab.i18n.reference > docs/languages.md
	$(BIN)/python -m babblelab.server.typescript > web/src/types.ts
	$(BIN)/python -m babblelab.server.body_views reachy-mini > web/test/fixtures/reachy-mini.view.json

bench: install
	$(BIN)/python bench/simulate.py

clean:
	rm -rf $(VENV) $(REACHY_VENV) $(REACHY2_VENV) web/node_modules web/dist var dist build
