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
DATA ?= data/landmarks

.PHONY: help setup setup-factory lint format test test-slow run demo assets dataset contact-sheet bench bench-memory bench-batch chaos train-landmarks finetune-landmarks gate-landmarks eval-landmarks eval-real train-inpaint train-correspondence eval-texture texture-figure clean

help:  ## this list
	@grep -E '^[a-z-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z-]+):.*## (.*)/  \1\t\2/' | expand -t 18

setup: $(VENV)/.installed node_modules/.installed chromium  ## the service's virtualenv, node modules and Chromium

$(VENV)/.installed: pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -c constraints.txt -e '.[dev]'
	touch $@

# The Khronos glTF validator, used by the tests, and the dashboard's 3D viewer (model-viewer).
node_modules/.installed: package.json package-lock.json
	npm ci --no-audit --no-fund --silent
	touch $@

# Debian's chromium: the browser of the dashboard tests (Playwright drives it).
.PHONY: chromium
chromium:
	@command -v chromium >/dev/null || ($(if $(filter 0,$(shell id -u)),,sudo) apt-get update -qq \
		&& $(if $(filter 0,$(shell id -u)),,sudo) env DEBIAN_FRONTEND=noninteractive \
		apt-get install -y -qq --no-install-recommends chromium)

# torch, anny and Blender: only needed to rebuild assets, data and models.
setup-factory: $(VENV)/.factory $(BVENV)/.installed  ## also the factory's: Blender (bpy) in its own virtualenv, torch

$(VENV)/.factory: $(VENV)/.installed
	$(PY) -m pip install -q -c constraints.txt -e '.[factory,dev]'
	touch $@

$(BVENV)/.installed: requirements-blender.txt
	test -x $(BVENV)/bin/python || $(PYTHON) -m venv $(BVENV)
	$(BVENV)/bin/python -m pip install -q --upgrade pip
	$(BVENV)/bin/python -m pip install -q -r requirements-blender.txt
	touch $@

# Lint, format check and types (mypy over the runtime packages; configured in pyproject.toml).
lint: setup  ## ruff and mypy
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .
	$(PY) -m mypy

# What ruff can fix by itself: formatting, import order, the safe fixes.
format: setup  ## what ruff can fix by itself
	$(PY) -m ruff format .
	$(PY) -m ruff check --fix .

test: setup  ## the test suite (real Valkey, gateway, workers, browser)
	$(PY) -m pytest -q

test-slow: setup-factory  ## the checks marked slow, which make test skips
	$(PY) -m pytest -q -m slow

# The service on one machine: an embedded Valkey (unless REDIS_URL or GD_REDIS_URL is set), a
# worker with beat and the gateway on 127.0.0.1:8000, state under ./var (services/run.py).
run: setup  ## the whole service on this machine; Ctrl-C stops it
	$(PY) -m services.run

# The bundled photo through the HTTP API of `make run` (which it starts for the demo when
# nothing answers on 127.0.0.1:8000); the artifacts go to OUT (default ./out).
DEMO_OUT = $(if $(filter command line,$(origin OUT)),$(OUT),out)
demo: setup  ## the bundled photo through the API (starts make run when nothing answers)
	$(PY) -m services.demo.submit --out $(DEMO_OUT)

# Every garment type unless GARMENT names one (its default "both" is the dataset's).
ASSET_GARMENT = $(if $(filter command line,$(origin GARMENT)),$(GARMENT),all)
assets: setup-factory  ## rebuild the garment templates (Blender) and their figures
	$(PY) -m services.factory.assets --garment $(ASSET_GARMENT)

dataset: setup  ## synthetic photos: OUT, COUNT, SEED, SPLIT
	$(PY) -m services.factory.synth.dataset --out $(OUT) --count $(COUNT) --seed $(SEED) --split $(SPLIT) \
		--garment $(GARMENT) --mode $(MODE) --width $(WIDTH) --height $(HEIGHT) --workers $(WORKERS)

# Contact sheets for docs/images: one on-model and one product-shot split.
contact-sheet: setup  ## the generator's contact sheets in docs/images
	$(PY) -m services.factory.synth.dataset --out build/sheet --count 16 --seed 7 --split test --no-progress $(LM_WORLD)
	$(PY) -m services.factory.synth.contact_sheet build/sheet --split test --count 16 --out docs/images/contact_sheet_model.jpg
	$(PY) -m services.factory.synth.dataset --out build/sheet-product --count 8 --seed 7 --split test --mode product \
		--no-progress $(LM_WORLD)
	$(PY) -m services.factory.synth.contact_sheet build/sheet-product --split test --count 8 --out docs/images/contact_sheet_product.jpg

# Landmark network: synthetic data (held-out texture families, light and bodies kept out of
# training for the "holdout" split), training (resumable), ONNX export, evaluation.
LM_DATA ?= data/landmarks
LM_EPOCHS ?= 8
LM_RESTART_EPOCHS ?= 1  # then a warm restart: a cosine from 5e-4 down to zero
LM_WORLD := --tops tshirt,long_sleeve,tank_top --bottoms trousers,shorts --outfits separates,skirt,dress,jacket
LM_TRAIN := --texture-families solid,stripes,checks,plaid,dots,floral,noise,gradient,colorblock,chest_print \
	--lighting softbox_front,key_left,key_right,high_key,dramatic \
	--bodies default,female_slim,female_average,male_average,male_heavy $(LM_WORLD)
LM_HOLD := --texture-families camouflage,text --lighting warm_window --bodies female_heavy,male_slim $(LM_WORLD)
LM_GEN = $(PY) -m services.factory.synth.dataset --width 192 --height 256 --workers $(WORKERS) --no-progress
# $(call LM_TRAIN_PHOTOS,DIR,SEED), $(call LM_PRODUCT_PHOTOS,DIR,SEED): a training split on a model / of product shots.
LM_TRAIN_PHOTOS = $(LM_GEN) --out $(1) --split train --count 7000 --seed $(2) $(LM_TRAIN)
LM_PRODUCT_PHOTOS = $(LM_GEN) --out $(1) --split train --count 3000 --seed $(2) --mode product $(LM_TRAIN)
LM_TRAIN_SPLIT = $(call LM_TRAIN_PHOTOS,$(LM_DATA),11)
LM_PRODUCT_SPLIT = $(call LM_PRODUCT_PHOTOS,$(LM_DATA)-product,12)
LM_VAL_SPLIT = $(LM_GEN) --out $(LM_DATA) --split val --count 400 --seed 11 $(LM_TRAIN)
LM_TEST_SPLIT = $(LM_GEN) --out $(LM_DATA) --split test --count 500 --seed 11 $(LM_TRAIN)
LM_HOLDOUT_SPLIT = $(LM_GEN) --out $(LM_DATA) --split holdout --count 500 --seed 11 $(LM_HOLD)
# The landmark photos' training splits, for the trainers that reuse them: made when missing.
define LM_SPLITS_WHEN_MISSING
test -f $(LM_DATA)/train/samples.jsonl || $(LM_TRAIN_SPLIT)
test -f $(LM_DATA)-product/train/samples.jsonl || $(LM_PRODUCT_SPLIT)
test -f $(LM_DATA)/val/samples.jsonl || $(LM_VAL_SPLIT)
endef

train-landmarks: setup-factory  ## generate the data and train models/landmarks.onnx (about 90 min here)
	$(LM_TRAIN_SPLIT)
	$(LM_PRODUCT_SPLIT)
	$(LM_VAL_SPLIT)
	$(LM_TEST_SPLIT)
	$(LM_HOLDOUT_SPLIT)
	$(PY) -m services.factory.training.train_landmarks --data $(LM_DATA) --data $(LM_DATA)-product --val $(LM_DATA) \
		--epochs $(LM_EPOCHS) --restart-epochs $(LM_RESTART_EPOCHS) --out $(CANDIDATE)/landmarks.onnx
	$(MAKE) --no-print-directory gate-landmarks

# Training goes on from the shipped network (a cosine restart on the same data), when a run from
# scratch would not fit a session: the model card says how many epochs of each it had.
LM_FINETUNE_EPOCHS ?= 4
# Weight of the parse loss's extra cost of a target-garment pixel called other (train_landmarks'
# parse_loss): a longer training on the synthetic world otherwise takes real targets into other.
LM_OTHER_MISS ?= 0.5
# Share of the training photos framed on one garment as shops crop (train_landmarks --garment-crops),
# and the weight of the loss on heatmap peaks of categories a photo has none of (--absent-peak).
LM_GARMENT_CROPS ?= 0.25
LM_ABSENT_PEAK ?= 0.25
# The candidate is the fine-tune averaged with the network it started from (training.weight_average),
# the start weighing LM_START_WEIGHT against the fine-tune's 1 (0: the fine-tune alone). The fine-tune
# alone finds fewer real tops and product shots; the average keeps the start's and most of the gains.
LM_START_WEIGHT ?= 1
# A round trains on photos of its own seed, which no earlier round saw (on-model LM_FINETUNE_SEED,
# product shots the next seed; train-landmarks' are 11 and 12), validated on train-landmarks' val split.
# A new round takes the next free pair of seeds (docs/synthetic_data.md says which rounds used which).
LM_FINETUNE_SEED ?= 13
LM_FINETUNE_DATA ?= $(LM_DATA)-seed$(LM_FINETUNE_SEED)
# The round's photos, made when missing.
define LM_FINETUNE_PHOTOS
test -f $(LM_FINETUNE_DATA)/train/samples.jsonl || $(call LM_TRAIN_PHOTOS,$(LM_FINETUNE_DATA),$(LM_FINETUNE_SEED))
test -f $(LM_FINETUNE_DATA)-product/train/samples.jsonl || \
	$(call LM_PRODUCT_PHOTOS,$(LM_FINETUNE_DATA)-product,$$(($(LM_FINETUNE_SEED) + 1)))
endef
# A part of the network to train alone, the rest frozen as shipped (train_landmarks --train-only;
# `type` or `presence`: that head, the heatmaps, the parse and the other head stay the shipped
# ones; the candidate is then the fine-tune itself, not an average); empty: all of it.
LM_TRAIN_ONLY ?=
finetune-landmarks: setup-factory  ## train models/landmarks.onnx further on fresh photos, then the gate
	test -f $(LM_DATA)/val/samples.jsonl || $(LM_VAL_SPLIT)
	test -f $(LM_DATA)/test/samples.jsonl || $(LM_TEST_SPLIT)
	test -f $(LM_DATA)/holdout/samples.jsonl || $(LM_HOLDOUT_SPLIT)
	$(LM_FINETUNE_PHOTOS)
	$(PY) -m services.factory.training.train_landmarks --data $(LM_FINETUNE_DATA) --data $(LM_FINETUNE_DATA)-product --val $(LM_DATA) \
		--init models/landmarks.onnx --epochs 0 --restart-epochs $(LM_FINETUNE_EPOCHS) --other-miss $(LM_OTHER_MISS) \
		--garment-crops $(LM_GARMENT_CROPS) --absent-peak $(LM_ABSENT_PEAK) --work build/landmarks-finetune \
		$(if $(LM_TRAIN_ONLY),--train-only $(LM_TRAIN_ONLY)) --out $(CANDIDATE)/finetuned.onnx
	$(if $(LM_TRAIN_ONLY),cp $(CANDIDATE)/finetuned.onnx $(CANDIDATE)/landmarks.onnx,$(PY) -m services.factory.training.weight_average \
		--model models/landmarks.onnx --weight $(LM_START_WEIGHT) --model $(CANDIDATE)/finetuned.onnx --weight 1 \
		--out $(CANDIDATE)/landmarks.onnx)
	$(MAKE) --no-print-directory gate-landmarks

# The candidate in $(CANDIDATE) replaces the shipped network only when its figures are no worse
# than the shipped reports' (services/factory/evaluation/gate.py; real photos when their sets are
# here), or with FORCE=1. The shipped real card's hand-written sections go on in the candidate's.
# A candidate of a new generator version is compared with the shipped network evaluated on the
# new test splits (the shipped report's photos are the old version's). That evaluation is kept in
# SHIPPED_LM_EVALS under the shipped file's digest: the next candidate of a round reuses it.
CANDIDATE ?= build/candidate
SHIPPED_LM_EVALS ?= build/shipped-eval-landmarks
gate-landmarks: setup  ## evaluate build/candidate/landmarks.onnx and ship it if no worse (FORCE=1: anyway)
	$(PY) -m services.factory.evaluation.eval_landmarks --data $(LM_DATA) --split test --split holdout \
		--model $(CANDIDATE)/landmarks.onnx --out $(CANDIDATE)/eval-landmarks.json --card $(CANDIDATE)/landmarks.md \
		--figure $(CANDIDATE)/landmark_predictions.jpg \
		--log build/landmarks/log.jsonl --log build/landmarks-finetune/log.jsonl
	rm -f $(CANDIDATE)/shipped-eval-landmarks.json
	$(PY) -m services.factory.evaluation.gate --same-photos --synthetic $(CANDIDATE)/eval-landmarks.json \
		|| { cached=$(SHIPPED_LM_EVALS)/$$(sha256sum models/landmarks.onnx | cut -c1-16).json; \
			$(PY) -m services.factory.evaluation.gate --same-photos --synthetic $(CANDIDATE)/eval-landmarks.json \
				--shipped-synthetic $$cached \
			|| { mkdir -p $(SHIPPED_LM_EVALS) && $(PY) -m services.factory.evaluation.eval_landmarks --data $(LM_DATA) \
				--split test --split holdout --model models/landmarks.onnx --out $$cached; } \
			&& cp $$cached $(CANDIDATE)/shipped-eval-landmarks.json; }
	mkdir -p $(CANDIDATE) && { test -f $(CANDIDATE)/landmarks-real.md || cp models/landmarks-real.md $(CANDIDATE)/; }
	if test -f $(REAL_DATA)/index.txt && test -f $(REAL_LANDMARKS)/annotations.csv; then \
		$(PY) -m services.factory.evaluation.eval_real --data $(REAL_DATA) --landmarks $(REAL_LANDMARKS) \
			--model $(CANDIDATE)/landmarks.onnx --out $(CANDIDATE)/eval-real.json --card $(CANDIDATE)/landmarks-real.md; \
	else rm -f $(CANDIDATE)/eval-real.json; fi
	$(PY) -m services.factory.evaluation.gate --synthetic $(CANDIDATE)/eval-landmarks.json --real $(CANDIDATE)/eval-real.json \
		--shipped-synthetic $$(ls $(CANDIDATE)/shipped-eval-landmarks.json 2>/dev/null || echo models/landmarks.eval.json) \
		|| test "$(FORCE)" = 1
	cp $(CANDIDATE)/landmarks.onnx $(CANDIDATE)/landmarks.md models/
	cp $(CANDIDATE)/eval-landmarks.json models/landmarks.eval.json
	cp $(CANDIDATE)/landmark_predictions.jpg docs/images/
	if test -f $(CANDIDATE)/eval-real.json; then \
		cp $(CANDIDATE)/eval-real.json models/landmarks-real.eval.json && cp $(CANDIDATE)/landmarks-real.md models/; fi
	@echo "shipped $(CANDIDATE)/landmarks.onnx as models/landmarks.onnx"

eval-landmarks: setup  ## the landmark network on the synthetic test splits (models/landmarks.md)
	$(PY) -m services.factory.evaluation.eval_landmarks --data $(DATA) --split test --split holdout

# Real development photos (research licence: evaluation only, never committed; data/ and build/
# are git-ignored). Extracted when missing from the repository snapshots that the session's fetch
# tool brings (github:51N84D/Virtual-Try-On, github:ATang0729/FashionAI-KeyPointsDetectionOfApparel).
REAL_DATA ?= data/real-dev
REAL_LANDMARKS ?= data/real-landmarks
REAL_TOOLS ?= ../shared/tools
VITON_GIT ?= /work/.mirror/51N84D+Virtual-Try-On/repo/.git
FASHIONAI_GIT ?= /work/.mirror/ATang0729+FashionAI-KeyPointsDetectionOfApparel/repo
eval-real: setup  ## the landmark network on the real development sets (models/landmarks-real.md)
	@test -f $(REAL_DATA)/index.txt || { test -d $(VITON_GIT) && bash $(REAL_TOOLS)/real_dev_set.sh $(VITON_GIT) $(REAL_DATA); } || \
		{ echo "eval-real: $(REAL_DATA) is missing and could not be extracted from $(VITON_GIT): fetch github:51N84D/Virtual-Try-On" \
		"and pass its git directory as VITON_GIT=, or point REAL_DATA= at an extracted set" >&2; exit 1; }
	@test -f $(REAL_LANDMARKS)/annotations.csv || { test -d $(FASHIONAI_GIT) && \
		bash $(REAL_TOOLS)/real_landmarks_dev_set.sh $(FASHIONAI_GIT) $(REAL_LANDMARKS); } || \
		{ echo "eval-real: $(REAL_LANDMARKS) is missing and could not be extracted from $(FASHIONAI_GIT): fetch" \
		"github:ATang0729/FashionAI-KeyPointsDetectionOfApparel and pass its git directory as FASHIONAI_GIT=," \
		"or point REAL_LANDMARKS= at an extracted set" >&2; exit 1; }
	$(PY) -m services.factory.evaluation.eval_real --data $(REAL_DATA) --landmarks $(REAL_LANDMARKS) \
		--card models/landmarks-real.md

# Inpainting network: atlases of the landmark data's textures, holes from its visibility maps
# (run after the data step of train-landmarks; generates that data when missing).
INPAINT_STEPS ?= 1500
train-inpaint: setup-factory  ## train models/inpaint.onnx
	test -f $(LM_DATA)/train/samples.jsonl || $(LM_TRAIN_SPLIT)
	test -f $(LM_DATA)/val/samples.jsonl || $(LM_VAL_SPLIT)
	$(PY) -m services.factory.training.train_inpaint --data $(LM_DATA) --steps $(INPAINT_STEPS) --out models/inpaint.onnx
	$(TEX_GEN)
	$(PY) -m services.factory.evaluation.eval_texture --data $(TEX_DATA) --split test --count 60 --card models/inpaint.md

# Dense-correspondence network: the landmark data (generated when missing), training (resumable),
# ONNX export, then the texture figures with and without it and its card. It is guided by the
# shipped landmark network's heatmaps: retrain it after a new landmark network ships.
CORR_EPOCHS ?= 4
# The texture figures with and without the network, and its card; then the training log it names.
CORR_FIGURES = $(TEX_GEN) && $(PY) -m services.factory.evaluation.eval_texture --data $(TEX_DATA) --split test \
	--count 60 --transfer-only --correspondence-card models/correspondence.md --correspondence-log
train-correspondence: setup-factory  ## train models/correspondence.onnx (about 60 min here, after the landmark data)
	$(LM_SPLITS_WHEN_MISSING)
	$(PY) -m services.factory.training.train_correspondence --data $(LM_DATA) --data $(LM_DATA)-product \
		--val $(LM_DATA) --epochs $(CORR_EPOCHS) --out models/correspondence.onnx
	$(CORR_FIGURES) build/correspondence/log.jsonl

# After a landmark round ships, quicker than training again: the shipped network goes on from its
# file for CORR_FINETUNE_EPOCHS on the round's photos, guided by the new network's heatmaps.
CORR_FINETUNE_EPOCHS ?= 2
CORR_FINETUNE_LR ?= 5e-4
finetune-correspondence: setup-factory  ## train models/correspondence.onnx further on the round's photos (about 30 min)
	$(LM_FINETUNE_PHOTOS)
	$(PY) -m services.factory.training.train_correspondence --data $(LM_FINETUNE_DATA) --data $(LM_FINETUNE_DATA)-product \
		--val $(LM_DATA) --init models/correspondence.onnx --epochs $(CORR_FINETUNE_EPOCHS) --lr $(CORR_FINETUNE_LR) \
		--work build/correspondence-finetune --out models/correspondence.onnx
	$(CORR_FIGURES) build/correspondence-finetune/log.jsonl

# Texture transfer and inpainting: 60 photos at 768x1024 (generated once), atlas 512.
TEX_DATA = $(if $(filter command line,$(origin DATA)),$(DATA),data/texture)
TEX_GEN = test -f $(TEX_DATA)/test/samples.jsonl || $(PY) -m services.factory.synth.dataset --out $(TEX_DATA) --split test \
	--count 60 --seed 21 --width 768 --height 1024 --workers $(WORKERS) --no-progress $(LM_TRAIN)
eval-texture: setup  ## texture transfer and inpainting figures
	$(TEX_GEN)
	$(PY) -m services.factory.evaluation.eval_texture --data $(TEX_DATA) --split test --count 60

# Before/after pictures of the texture transfer (predicted landmarks, data of eval-texture).
texture-figure: setup-factory  ## the texture figure in docs/images
	$(PY) -m services.factory.evaluation.texture_figure --data $(TEX_DATA) --split test --count 6 --out docs/images/texture_transfer.jpg

bench: setup  ## pipeline and service benchmarks (reports/)
	$(PY) -m services.benchmarks.pipeline
	$(PY) -m services.benchmarks.service

# Faults while jobs of several tenants run (not in CI): every submission accounted for.
CHAOS_JOBS ?= 200
CHAOS_FAULTS ?= 10
chaos: setup  ## faults while jobs of several tenants run: every submission accounted for
	$(PY) -m services.benchmarks.chaos --jobs $(CHAOS_JOBS) --faults $(CHAOS_FAULTS)

# The worst accepted upload's memory above an idle worker (the pixel limit, 8- and 16-bit PNG).
bench-memory: setup  ## peak memory of the largest accepted uploads
	$(PY) -m services.benchmarks.memory

# A 200-item catalog batch by URL through make run's stack, with 1 and 2 worker processes.
bench-batch: setup  ## a 200-item batch by URL with 1 and 2 worker processes
	$(PY) -m services.benchmarks.service --only batch

clean:  ## remove the virtualenvs, node modules and caches
	rm -rf $(VENV) $(BVENV) .pytest_cache node_modules
