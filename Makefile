# The two commands a fresh Debian machine needs (see README.md):
#   make run   — install what is missing, build, run the main job
#   make test  — install what is missing, build, run every test
.PHONY: run test deps build bench

deps:
	bash scripts/install-deps.sh

build: deps
	cargo build --release

run: build
	bash scripts/main-job.sh

test: deps
	cargo build --all-targets
	cargo test --no-fail-fast

bench: deps
	cargo bench
