# rtahs — everything runs from here on a fresh machine with Python 3.11, pip and make.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
RESULTS ?= results
# parallel runs of a campaign; the results are the same bytes for any value
JOBS    ?= $(shell nproc 2>/dev/null || echo 1)

CAMPAIGNS := delay-identification sine-sweep force-balance free-vibration viv thesis free-vibration-corrected flutter flutter-bridge buffeting rths-benchmark
REPORTS   := $(addprefix report-,$(CAMPAIGNS))

.PHONY: help install test test-cpus bench crash-test recordings clean $(CAMPAIGNS) $(REPORTS)

help:
	@echo "make free-vibration   the main job: 108-case free-vibration campaign + report (simulated rig)"
	@echo "make test             set up .venv and run the tests (TESTS=path to run some)"
	@echo "make test-cpus        the tests once per OpenBLAS kernel (Haswell, Sandybridge, Prescott)"
	@echo "make bench            speed benchmark -> results/bench/bench.json (BENCH_ARGS=\"--skip-large --repeats 3\" to shorten)"
	@echo "make crash-test       the 108-case campaign SIGKILLed 10 times and resumed -> results/crash_test/"
	@echo "make recordings       regenerate the golden recordings in tests/data/recordings"
	@echo "make <campaign>        run a campaign: $(CAMPAIGNS)"
	@echo "make report-<campaign> rebuild a campaign's report from stored data"

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@# the editable install is not byte-compiled by pip; where PYTHONDONTWRITEBYTECODE is set, every
	@# start would compile rtahs again (~0.1 s): compile it once (a later edit is recompiled in memory)
	$(BIN)/python -m compileall -q rtahs
	touch $(STAMP)

install: $(STAMP)

# pytest exits 5 when it collects no test: that is a failure here, never a silent pass.
PYTEST = $(BIN)/python -m pytest -q $(TESTS); rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make: pytest collected no tests" >&2; exit 1; fi; \
	exit $$rc
# the OpenBLAS kernels this CPU can run that change float64 results in their last bits
BLAS_KERNELS := Haswell Sandybridge Prescott

test: $(STAMP)
	@$(PYTEST)

# the suite (or TESTS="tests/replay ...") once per OpenBLAS kernel: results that hold on any CPU
test-cpus: $(STAMP)
	@for kernel in $(BLAS_KERNELS); do echo "OPENBLAS_CORETYPE=$$kernel"; \
	OPENBLAS_CORETYPE=$$kernel $(MAKE) --no-print-directory test || exit 1; done

bench: $(STAMP)
	$(BIN)/python -m rtahs.bench --out $(RESULTS)/bench $(BENCH_ARGS)

crash-test: $(STAMP)
	$(BIN)/python -m rtahs.crashtest --out $(RESULTS)/crash_test --jobs $(JOBS)

# golden recordings replayed by the tests: regenerate when the format or the physics changes on purpose
recordings: $(STAMP)
	$(BIN)/python -m rtahs.recordings --out tests/data/recordings

$(CAMPAIGNS): $(STAMP)
	$(BIN)/rtahs campaign campaigns/$(subst -,_,$@).yaml --out $(RESULTS) --jobs $(JOBS)

$(REPORTS): $(STAMP)
	$(BIN)/rtahs report $(RESULTS)/$(subst -,_,$(patsubst report-%,%,$@)) --jobs $(JOBS)

clean:
	rm -rf $(RESULTS)/*/ build *.egg-info
