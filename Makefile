PYTHON ?= python3

.PHONY: setup clang test test-fast lint fuzz mutate generate report verify bench clean

setup:            ## install dyncodegen (editable) with its test dependencies, and clang for the libFuzzer test
	$(PYTHON) -m pip install -e '.[test]'
	@$(MAKE) --no-print-directory clang

clang:            ## clang with libFuzzer (tests/codegen/test_fuzz_c.py): found, or installed with apt-get when root
	@if command -v clang >/dev/null 2>&1 || command -v clang-14 >/dev/null 2>&1; then \
	  echo "clang: found"; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "clang: installing clang-14 and libclang-rt-14-dev (libFuzzer) with apt-get"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get install -y -q clang-14 libclang-rt-14-dev >/dev/null 2>&1 \
	  || { apt-get update -q >/dev/null 2>&1 && apt-get install -y -q clang-14 libclang-rt-14-dev >/dev/null 2>&1; } \
	  || echo "clang: apt-get failed; tests/codegen/test_fuzz_c.py will be skipped"; \
	else \
	  echo "clang: not found; install clang with libFuzzer to run tests/codegen/test_fuzz_c.py (skipped without it)"; \
	fi

test:             ## lint, then the whole test suite (what CI runs)
	$(PYTHON) -m ruff check src tests
	$(PYTHON) -m pytest -q

test-fast:        ## the daily loop: lint, then everything but the slow and study tests (under 2 min, warm cache)
	$(PYTHON) -m ruff check src tests
	$(PYTHON) -m pytest -q -m "not slow and not study"

lint:
	$(PYTHON) -m ruff check src tests

fuzz:             ## the fuzzers, long: the API properties for 10 min, libFuzzer 2 min per target
	@start=$$(date +%s); \
	DYNCODEGEN_HYPOTHESIS_SECONDS=600 DYNCODEGEN_FUZZ_SECONDS=120 $(PYTHON) -m pytest -q -s \
	  tests/runtime/test_fuzz_api.py tests/codegen/test_fuzz_c.py; status=$$?; \
	echo "make fuzz: ran $$(( $$(date +%s) - start )) s"; exit $$status

mutate:           ## the mutation lane (tests/mutate.py, on demand, not CI): mutants of the core the suite misses
	$(PYTHON) tests/mutate.py --out mutants.json

generate:         ## regenerate generated/ from gen/*.toml
	for r in gen/*.toml; do dyncodegen generate $$r --out generated/$$(basename $$r .toml) || exit 1; done

report:           ## docs/opcount.md (counts, compared by a test) and docs/opcount_timings.md
	dyncodegen opcount --format markdown --out docs/opcount.md
	dyncodegen opcount --timings --plot docs/opcount_sweep.png --out docs/opcount_timings.md

verify:           ## docs/verification (the chapter's experiment, compared by a test) and docs/lagged.md
	dyncodegen verify fivebar_elastic --out docs/verification
	dyncodegen lag-study --out docs/lagged.md

bench:            ## forward-dynamics timings against Pinocchio and CasADi; simulation against MuJoCo
	dyncodegen bench fivebar
	dyncodegen bench fivebar_elastic
	dyncodegen bench simulate

clean:
	dyncodegen cache clear
