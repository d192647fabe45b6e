PYTHON ?= python3

.PHONY: setup test lint generate report verify bench clean

setup:            ## install dyncodegen (editable) with its test dependencies
	$(PYTHON) -m pip install -e '.[test]'

test:             ## lint, then the whole test suite
	$(PYTHON) -m ruff check src tests
	$(PYTHON) -m pytest -q

lint:
	$(PYTHON) -m ruff check src tests

generate:         ## regenerate generated/ from gen/*.toml
	for r in gen/*.toml; do dyncodegen generate $$r || exit 1; done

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
