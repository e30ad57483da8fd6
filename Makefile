# The README's commands. Each installs what it needs when it is missing.
.PHONY: demo test lint fmt

## Start the demo server on http://127.0.0.1:8080 (SQLite + local media in ./cairn-data).
demo:
	bash scripts/demo.sh

## Run every test: Rust (SQLite and PostgreSQL), JS lint/type check, browser tests in Chromium.
test:
	bash scripts/test.sh

## The static checks CI runs besides the tests.
lint:
	bash -c 'source scripts/lib.sh && ensure_build_deps'
	cargo fmt --all -- --check
	cargo clippy --all-targets -- -D warnings

fmt:
	cargo fmt --all
