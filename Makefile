# The two commands of the README: `make example` (the main job) and `make test`.
# Both bootstrap .venv idempotently: the stamp is rebuilt only when pyproject.toml changes.

PYTHON ?= python3.11
VENV := .venv
STAMP := $(VENV)/.photo2relief-installed
# The registry light files (CC0 HDRIs from npm) in .cache/hdri, redone when the manifest changes.
LIGHTS := .cache/hdri/.fetched

.PHONY: example example-depth serve test bench lights clean-venv

$(STAMP): pyproject.toml
	test -x $(VENV)/bin/python || $(PYTHON) -m venv $(VENV)
	$(VENV)/bin/python -m pip install --quiet --upgrade pip
	# torch first, pinned: anything looser can pull a multi-GB CUDA build.
	$(VENV)/bin/python -m pip install --quiet torch==2.13.0
	$(VENV)/bin/python -m pip install --quiet -e '.[torch,datagen,masks,serve,dev]'
	$(VENV)/bin/python -m pip install --quiet --no-deps mediapipe==0.10.21
	touch $(STAMP)

$(LIGHTS): $(STAMP) hdri_manifest.json
	$(VENV)/bin/datagen fetch-lights
	touch $(LIGHTS)

# The main job: the bundled example photos to reliefs with the shipped default model.
example: $(STAMP)
	$(VENV)/bin/relief-predict examples/photos --out out/example --formats exr,png,preview,stl,3mf

# The local web app (http://127.0.0.1:7860/; RELIEF_SERVE_ARGS="--port 8000" to change).
serve: $(STAMP)
	$(VENV)/bin/relief-serve $(RELIEF_SERVE_ARGS)

# The classical path on the bundled example depth map.
example-depth: $(STAMP)
	$(VENV)/bin/relief-from-depth examples/bust.exr --out out/example-depth --formats exr,png,preview,stl,3mf

# Debian's chromium and its driver for the web app's browser test, installed once where
# apt-get works (as root); elsewhere that test is skipped with its reason.
BROWSER := .cache/.browser
$(BROWSER):
	command -v chromedriver >/dev/null || { [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && \
		{ apt-get install -y -q chromium chromium-driver >/dev/null 2>&1 || \
		  { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q chromium chromium-driver >/dev/null 2>&1; }; }; } || \
		echo "chromium could not be installed: the web app's browser test will be skipped"
	mkdir -p .cache && touch $(BROWSER)

# The real clients and the cluster the tests drive: PrusaSlicer and admesh (the plaque's
# solids sliced and checked), Slurm and munge (the build's array job on a one-node cluster),
# from Debian, installed once where apt-get works (as root); elsewhere those tests are skipped
# with their reason.
CLIENTS := .cache/.clients
$(CLIENTS):
	{ command -v prusa-slicer && command -v admesh && command -v slurmctld && command -v munged; } >/dev/null || \
	{ [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null && \
		{ DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends $(CLIENT_PACKAGES) >/dev/null 2>&1 || \
		  { apt-get update -q >/dev/null 2>&1 && DEBIAN_FRONTEND=noninteractive apt-get install -y -q \
		    --no-install-recommends $(CLIENT_PACKAGES) >/dev/null 2>&1; }; }; } || \
		echo "PrusaSlicer, admesh or Slurm could not be installed: the tests that need them will be skipped"
	mkdir -p .cache && touch $(CLIENTS)
CLIENT_PACKAGES := prusa-slicer admesh slurm-wlm munge

# ruff (configured in pyproject.toml) first: style and pyflakes in seconds, then the tests
# with the package's doctests.
test: $(STAMP) $(LIGHTS) $(BROWSER) $(CLIENTS)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/python -m pytest

bench: $(STAMP) $(LIGHTS)
	$(VENV)/bin/python benchmarks/poisson.py
	$(VENV)/bin/python benchmarks/train_step.py
	$(VENV)/bin/python benchmarks/predict.py
	$(VENV)/bin/python benchmarks/datagen_cost.py

lights: $(LIGHTS)

clean-venv:
	rm -rf $(VENV)
