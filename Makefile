# The two commands a fresh Debian machine needs (see README.md):
#   make run   — install what is missing, build, run the main job (no Python)
#   make test  — install what is missing (and the tests' Python venv .venv/), build, run every test
.PHONY: run test deps test-deps build bench

deps:
	bash scripts/install-deps.sh

test-deps:
	bash scripts/install-deps.sh --test

build: deps
	cargo build --release

run: build
	bash scripts/main-job.sh

test: test-deps
	cargo build --all-targets
	cargo test --no-fail-fast

bench: deps
	cargo bench
