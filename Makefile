# Options are make variables: make assets GARMENT=tshirt
PYTHON ?= python3
VENV := .venv
BVENV := .venv-blender
PY := $(VENV)/bin/python
GARMENT ?= both

.PHONY: setup setup-factory test test-slow assets clean

setup: $(VENV)/.installed node_modules/.installed

$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $@

# The Khronos glTF validator, used by the tests.
node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --silent
	touch $@

# torch, anny and Blender: only needed to rebuild assets, data and models.
setup-factory: $(VENV)/.factory $(BVENV)/.installed

$(VENV)/.factory: $(VENV)/.installed
	$(PY) -m pip install -q -c constraints.txt -e '.[factory,dev]'
	touch $@

$(BVENV)/.installed: requirements-blender.txt
	test -x $(BVENV)/bin/python || $(PYTHON) -m venv $(BVENV)
	$(BVENV)/bin/python -m pip install -q --upgrade pip
	$(BVENV)/bin/python -m pip install -q -r requirements-blender.txt
	touch $@

test: setup
	$(PY) -m pytest -q

test-slow: setup-factory
	$(PY) -m pytest -q -m slow

assets: setup-factory
	$(PY) -m services.factory.assets --garment $(GARMENT)

clean:
	rm -rf $(VENV) $(BVENV) .pytest_cache node_modules
