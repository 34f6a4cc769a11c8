# saf-book: two commands on a fresh machine -- `make book` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
FIDELITY ?= ci
# npm's own record of an install from package-lock.json (the book's vendored JavaScript)
NODE_STAMP := node_modules/.package-lock.json

.PHONY: install test bench book lab clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev,book,parquet,distributed]'
	# ipykernel 7 logs a TCP-encryption warning at every start and a KeyboardInterrupt
	# note when papermill shuts a kernel down; cell errors still reach papermill.
	mkdir -p $(VENV)/etc/ipython
	echo 'c.IPKernelApp.log_level = "CRITICAL"' > $(VENV)/etc/ipython/ipython_kernel_config.py
	touch $(STAMP)

install: $(STAMP)

$(NODE_STAMP): package.json package-lock.json
	npm ci --no-audit --no-fund --loglevel=error

# The book tests (tests/test_book*.py) build the book themselves, so `test` needs the
# JavaScript that the build vendors.
test: $(STAMP) $(NODE_STAMP)
	$(PY) -m pytest -q

# Execute every notebook with papermill (FIDELITY=ci|paper) into _build/staging and
# build _build/html with jupyter-book -W -n --keep-going. Open _build/html/index.html.
book: $(STAMP) $(NODE_STAMP)
	$(PY) tools/build_book.py --fidelity $(FIDELITY)

# Run the notebooks interactively (as root, e.g. in a container, Jupyter needs --allow-root).
LAB_ARGS ?= $(if $(filter 0,$(shell id -u)),--allow-root,)
lab: $(STAMP)
	$(VENV)/bin/jupyter lab --notebook-dir=book $(LAB_ARGS)

bench: $(STAMP)
	$(PY) -m benchmarks

clean:
	rm -rf _build .pytest_cache
