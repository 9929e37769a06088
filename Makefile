# Two entry points for a fresh Debian machine with Python 3.11 or newer (3.11 first; README):
#   make run   - set up, generate the default houses, evaluate the shipped checkpoint and
#                frontier on 10 benchmark episodes, redraw every figure into runs/figures
#   make test  - set up, run the test suite
#   make reproduce - the whole paper study, resumable (explorenav study run recipes/study/paper.yaml)
VENV ?= .venv
PY := $(VENV)/bin/python
EXPLORENAV := $(VENV)/bin/explorenav
CHECKPOINT ?= checkpoints/cpu/il_rl_map_rgb_r2_s0/ppo/last.pt
# The Python .venv is made with: the first of these that is 3.11 or newer. 3.11 first: the README names it first, CI
# runs it, and every dependency has a wheel for it.
PYTHON ?= $(firstword $(foreach p,python3.11 python3 python3.13 python3.12,$(shell $(p) -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null && echo $(p))))
# pybullet's newest release (3.2.7) has wheels up to CPython 3.11 only: on a newer Python pip compiles it from source
PYBULLET_COMPILES = $(shell $(PYTHON) -c 'import sys; print("yes" if sys.version_info >= (3, 12) else "")' 2>/dev/null)

.PHONY: setup run test bench reproduce

setup: $(VENV)/.installed

$(VENV)/.installed: pyproject.toml
	@if [ -z "$(PYTHON)" ]; then echo "make: no Python 3.11 or newer (tried python3.11, python3, python3.13, python3.12); install one: apt-get install python3" >&2; exit 2; fi
	@echo "setting up $(VENV) with $(PYTHON) ($$($(PYTHON) --version))"
	@# open3d links against libusb-1.0 (Debian package libusb-1.0-0)
	@if ! ldconfig -p | grep -q 'libusb-1.0.so.0'; then \
		SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
		$$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq libusb-1.0-0; \
	fi
	@if [ -n "$(PYBULLET_COMPILES)" ]; then \
		echo "note: pybullet has no wheel for $$($(PYTHON) --version) (its wheels stop at 3.11): pip compiles it from its 80 MB source archive," \
			"about 6 minutes on 2 cores (5 min 49 s measured for Python 3.12), with a C++ compiler and the Python headers"; \
		if ! command -v g++ >/dev/null 2>&1 || ! $(PYTHON) -c 'import os, sys, sysconfig; sys.exit(not os.path.exists(os.path.join(sysconfig.get_path("include"), "Python.h")))'; then \
			SUDO=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
			$$SUDO apt-get update -qq && $$SUDO apt-get install -y -qq g++ python3-dev; \
		fi; \
	fi
	$(PYTHON) -m venv $(VENV)
	@# torch first, pinned: this exact version is a CPU build on local disk; a looser spec pulls CUDA
	$(PY) -m pip install -q torch==2.13.0
	$(PY) -m pip install -q -e .
	touch $@

$(VENV)/.installed-test: $(VENV)/.installed
	@# the test extras: pytest, and ray for the study runner's cluster test (about 250 MB)
	$(PY) -m pip install -q -e '.[test]'
	touch $@

data/houses/train/train_019.json: | setup
	$(EXPLORENAV) houses generate --split train --count 20 --seed 0
data/houses/test/test_019.json: | setup
	$(EXPLORENAV) houses generate --split test --count 20 --seed 0

run: setup data/houses/train/train_019.json data/houses/test/test_019.json
	$(EXPLORENAV) houses stats data/houses/train
	$(EXPLORENAV) houses stats data/houses/test
	$(EXPLORENAV) eval --task coverage --agent $(CHECKPOINT) --episodes 10 --runs 1 --workers 2 --out runs/quick_eval/learned
	$(EXPLORENAV) eval --task coverage --agent frontier --episodes 10 --runs 1 --workers 2 --out runs/quick_eval/frontier
	$(EXPLORENAV) figures --out runs/figures

# the whole paper study (explorenav study plan recipes/study/paper.yaml shows what is left and its cost)
reproduce: setup
	$(EXPLORENAV) study run recipes/study/paper.yaml

test: $(VENV)/.installed-test
	$(PY) -m pytest

bench: setup data/houses/test/test_019.json
	$(EXPLORENAV) bench env
