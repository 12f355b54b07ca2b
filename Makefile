# Standalone bootstrap: `make demo` and `make test` create .venv on first use.
# DDS stays on this machine: loopback discovery and a domain id of our own.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.bootstrap-stamp
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 61

# Python's bytecode cache lives in .venv/pycache and is written even where the environment sets
# PYTHONDONTWRITEBYTECODE (this machine's shells do): without a cache every process (each node,
# each ripf-nav run, each test worker) compiled numpy, rclpy and this package from source again,
# about 1 CPU-s a start. Measured on 2 cores: the tests not marked alone 350 -> 316 s (632 -> 560
# CPU-s), the alone ones 226 -> 198 s. Nothing is written into the source tree.
export PYTHONPYCACHEPREFIX ?= $(abspath $(VENV))/pycache
unexport PYTHONDONTWRITEBYTECODE

# --no-compile: pip byte-compiled every installed module (numpy, matplotlib, dask, the ROS
# wheels, ...: 30 of the bootstrap's 64 CPU-s); Python compiles the modules a run imports on
# first use instead.
PIP_INSTALL := $(PY) -m pip install --quiet --no-compile --disable-pip-version-check \
	-c constraints.txt

.PHONY: bootstrap demo plan readme-figure test fuzz clean

$(STAMP): requirements.txt constraints.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(PIP_INSTALL) pip
	$(PIP_INSTALL) -r requirements.txt
	$(PIP_INSTALL) --no-build-isolation --no-deps -e .
	touch $(STAMP)

bootstrap: $(STAMP)

demo: $(STAMP)
	rm -rf out/demo
	$(VENV)/bin/ripf-nav demo --scenario fixed_local_minima --out out/demo

# README's opening picture: the ward demo over ROS 2 (figure and animation) into doc/. A DDS run
# on a loaded machine is not bit-reproducible: the figure is regenerated, not compared.
readme-figure: $(STAMP)
	rm -rf out/readme_figure
	$(VENV)/bin/ripf-nav demo --scenario ward --gif --timeout 240 --speed 3 --out out/readme_figure
	cp out/readme_figure/trajectory.png doc/ward_demo.png
	cp out/readme_figure/trajectory.gif doc/ward_demo.gif

plan: $(STAMP)
	$(VENV)/bin/ripf-nav plan --scenario fixed_local_minima --method all --plot out/fixed_local_minima.png

test: $(STAMP)
	$(PY) -m pytest -m 'not alone'
	$(PY) -m pytest -m alone -n 0

# The Hypothesis tests (Hypothesis's pytest plugin marks each @given test 'hypothesis') under
# the fuzz profile of test/conftest.py: random examples, 10x each test's max_examples, the
# example database on; one process, so the node tests among them have the machine.
fuzz: $(STAMP)
	HYPOTHESIS_PROFILE=fuzz $(PY) -m pytest -m hypothesis -n 0

clean:
	rm -rf $(VENV) build install log out .pytest_cache .hypothesis
