# Each target bootstraps .venv from nothing, so on a fresh machine it is the only command needed.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: run test test-fast bench docker clean

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/uav-gcs up

# Two parts: the in-process tests and the lockstep mission files two at a time (one per core;
# a mission file's items on one worker), then the real-time ones alone (tests/conftest.py's
# SERIAL_MODULES).
test: $(STAMP)
	$(BIN)/python -m pytest -q -n 2 --dist loadgroup -m "not serial"
	$(BIN)/python -m pytest -q -m serial

# The pure cores' tests, in under a minute: the loop while editing (`make test` is CI's).
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow" tests

bench: $(STAMP)
	$(BIN)/uav-sitl bench

# Builds the image; where the host trusts a TLS-intercepting proxy's CA, hand it to pip in the build.
docker:
	@if [ -s /etc/ssl/certs/ca-certificates.crt ] && [ ! -e docker/extra-ca.pem ]; then \
	  cp /etc/ssl/certs/ca-certificates.crt docker/extra-ca.pem; fi
	docker build --network host -t uav-sitl .

clean:
	rm -rf $(VENV) build *.egg-info
