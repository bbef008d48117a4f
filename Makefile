# Options are make variables: make assets GARMENT=tshirt
PYTHON ?= python3
VENV := .venv
BVENV := .venv-blender
PY := $(VENV)/bin/python
GARMENT ?= both
OUT ?= data/synthetic
COUNT ?= 1000
SEED ?= 0
SPLIT ?= train
MODE ?= model
WIDTH ?= 384
HEIGHT ?= 512
WORKERS ?= 2
DATA ?= data/synthetic

.PHONY: setup setup-factory test test-slow assets dataset contact-sheet bench clean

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

dataset: setup
	$(PY) -m services.factory.dataset --out $(OUT) --count $(COUNT) --seed $(SEED) --split $(SPLIT) \
		--garment $(GARMENT) --mode $(MODE) --width $(WIDTH) --height $(HEIGHT) --workers $(WORKERS)

# Contact sheets for docs/images: one on-model and one product-shot split.
contact-sheet: setup
	$(PY) -m services.factory.dataset --out build/sheet --count 16 --seed 7 --split test --no-progress
	$(PY) -m services.factory.contact_sheet build/sheet --split test --count 16 --out docs/images/contact_sheet_model.jpg
	$(PY) -m services.factory.dataset --out build/sheet-product --count 8 --seed 7 --split test --mode product --no-progress
	$(PY) -m services.factory.contact_sheet build/sheet-product --split test --count 8 --out docs/images/contact_sheet_product.jpg

bench: setup
	$(PY) -m services.factory.bench

clean:
	rm -rf $(VENV) $(BVENV) .pytest_cache node_modules
