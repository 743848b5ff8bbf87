# The two set-up commands of the README: `make demo` (the main job) and `make test`.
# Each creates .venv with the project installed when it is missing or out of date.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
export SDL_VIDEODRIVER ?= dummy
export SDL_AUDIODRIVER ?= dummy

.PHONY: demo test lint format sysdeps bench

# Debian packages for the real-window screenshot test (Xvfb) and MuJoCo offscreen
# rendering (EGL/OSMesa). Installed only where missing and only when we are root;
# elsewhere the tests that need them say which package is missing and skip.
SYSDEPS := xvfb x11-apps imagemagick libosmesa6 libegl1 libegl-mesa0 libgl1-mesa-dri

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --disable-pip-version-check --upgrade pip
	$(BIN)/python -m pip install --quiet --disable-pip-version-check -e '.[dev]'
	touch $(STAMP)

# The main job: a dry run of both pilot studies with simulated participants (one full
# Williams square of the six modes each), then the analysis report with the primary
# tests' error rates checked on 100 simulated studies of the design. Re-running it
# continues unfinished sessions and never overwrites recorded ones. Both studies are one
# batch in one pool, the forwarder's sessions (the long ones) first: the loader's short
# sessions then fill the end of the run, where one core would wait for the other's last
# forwarder session, and the workers start once.
DEMO_OUT    := out/demo
DEMO_REPORT := out/demo-report
DEMO_N      ?= 6
demo: $(STAMP)
	$(BIN)/atvs dry-run protocols/pilot-forwarder.toml protocols/pilot-loader.toml \
	  --participants $(DEMO_N) --jobs 2 --seed 1 --out $(DEMO_OUT) --resume
	$(BIN)/atvs analyze $(DEMO_OUT) --report $(DEMO_REPORT) --check-error-rates 100 --jobs 2

test: $(STAMP) sysdeps lint
	$(BIN)/pytest

# The performance budget on this machine (several minutes; README "Performance").
bench: $(STAMP)
	$(BIN)/atvs bench --json benchmarks/latest.json

sysdeps:
	@if command -v Xvfb >/dev/null && ldconfig -p | grep -q libOSMesa; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	    --no-install-recommends $(SYSDEPS)) >/dev/null || echo "note: apt-get failed"; \
	else echo "note: install $(SYSDEPS) for the window screenshot and rendering tests"; fi

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .
