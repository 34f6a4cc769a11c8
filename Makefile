# saf-book: two commands on a fresh machine -- `make book` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
# `make book` builds the paper's studies; `make book FIDELITY=ci` is the quick preview
# (make test always builds at ci fidelity, see tests/_book_build.py).
FIDELITY ?= paper
# npm's own record of an install from package-lock.json (the book's vendored JavaScript)
NODE_STAMP := node_modules/.package-lock.json

.PHONY: install test bench bench-book book lab clean system-deps maps

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev,book,parquet,distributed,cluster]'
	# ipykernel 7 logs a TCP-encryption warning at every start and a KeyboardInterrupt
	# note when papermill shuts a kernel down; cell errors still reach papermill.
	mkdir -p $(VENV)/etc/ipython
	echo 'c.IPKernelApp.log_level = "CRITICAL"' > $(VENV)/etc/ipython/ipython_kernel_config.py
	# compile the numba kernels into their disk cache now, not in the first notebook
	$(PY) tools/warm_cache.py
	touch $(STAMP)

install: $(STAMP)

$(NODE_STAMP): package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error

# The book's browser tests drive Debian's Chromium and the build vendors JavaScript with
# npm: install them with apt-get when they are missing and we may (root), otherwise stop
# at once with the command to run -- before the minutes of the Python install.
system-deps:
	@sh tools/system_deps.sh chromium npm

# The book tests (tests/test_book*.py) build the book themselves, so `test` needs the
# JavaScript that the build vendors.
test: system-deps $(STAMP) $(NODE_STAMP)
	$(PY) -m pytest -q

# Execute every notebook with papermill (FIDELITY=paper|ci) into _build/staging and
# build _build/html with jupyter-book -W -n --keep-going. Open _build/html/index.html.
# Executed notebooks are cached under _build/cache/ (keyed by code, saf_core, fidelity
# and the pinned environment), independent notebooks run in parallel on every core.
book: $(STAMP) $(NODE_STAMP)
	$(PY) tools/build_book.py --fidelity $(FIDELITY)

# Run the notebooks interactively (as root, e.g. in a container, Jupyter needs --allow-root);
# jupyterlab-myst (book extra) renders the MyST roles and directives of the prose.
LAB_ARGS ?= $(if $(filter 0,$(shell id -u)),--allow-root,)
lab: $(STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=book $(LAB_ARGS)

# Every benchmark, each against a baseline timed in the same run: benchmarks/results/latest.json
bench: $(STAMP)
	$(PY) -m benchmarks

# Fresh build of the book, then a rebuild after a prose edit, timed (minutes: not in bench);
# BENCH_RUNS times, median and range into benchmarks/results/book_build.json.
BENCH_RUNS ?= 3
bench-book: $(STAMP) $(NODE_STAMP)
	$(PY) tools/bench_book.py --fidelity $(FIDELITY) --runs $(BENCH_RUNS)

# The paper's maps recomputed by simulation: book/data/maps_*.parquet (+ .json settings),
# committed and read by chapters 4 and 5. Resumable. MAPS=ci: a coarse grid in _build/maps-ci.
# `saf maps` does the work: SAF_SCHEDULER=tcp://HOST:PORT runs the cells on a dask cluster.
MAPS ?= full
maps: $(STAMP)
	$(PY) tools/make_maps.py --fidelity $(MAPS)

clean:
	rm -rf _build .pytest_cache
