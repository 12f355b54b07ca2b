# Standalone bootstrap: `make demo` and `make test` create .venv on first use.
# DDS stays on this machine: loopback discovery and a domain id of our own.
VENV ?= .venv
PYTHON ?= python3
PY := $(VENV)/bin/python
STAMP := $(VENV)/.bootstrap-stamp
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export ROS_DOMAIN_ID ?= 61

.PHONY: bootstrap demo plan test clean

$(STAMP): requirements.txt constraints.txt setup.py package.xml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c constraints.txt pip
	$(PY) -m pip install --quiet -c constraints.txt -r requirements.txt
	$(PY) -m pip install --quiet -c constraints.txt --no-build-isolation --no-deps -e .
	touch $(STAMP)

bootstrap: $(STAMP)

demo: $(STAMP)
	rm -rf out/demo
	$(VENV)/bin/ripf-nav demo --scenario fixed_local_minima --out out/demo

plan: $(STAMP)
	$(VENV)/bin/ripf-nav plan --scenario fixed_local_minima --method all --plot out/fixed_local_minima.png

test: $(STAMP)
	$(PY) -m pytest -m 'not alone'
	$(PY) -m pytest -m alone -n 0

clean:
	rm -rf $(VENV) build install log out .pytest_cache .hypothesis
