#!/usr/bin/env bash
# One script, two commands (README):  ./run.sh main   — set up everything and run the main job on the emulated rig
#                                      ./run.sh test   — set up everything and run the test suite
# Set-up is idempotent and asks no questions: Debian/Ubuntu system libraries (libusb-1.0-0 for pyrealsense2,
# python3-venv; openssl for the tests), a virtualenv in .venv, and the package with its test extra.
set -euo pipefail
cd "$(dirname "$0")"

job=${1:-}
case "$job" in main|test) shift ;; *) echo "usage: ./run.sh main|test [extra args]" >&2; exit 2 ;; esac

PY=${PYTHON:-python3.11}
command -v "$PY" >/dev/null || PY=python3

apt_need=()
dpkg -s libusb-1.0-0 >/dev/null 2>&1 || apt_need+=(libusb-1.0-0)
"$PY" -c 'import ensurepip, venv' >/dev/null 2>&1 || apt_need+=(python3-venv)
if [ "$job" = test ] && ! command -v openssl >/dev/null; then apt_need+=(openssl); fi  # test_bus_tls.py's certificates
if [ ${#apt_need[@]} -gt 0 ] && command -v apt-get >/dev/null; then
  sudo=""; [ "$(id -u)" -eq 0 ] || sudo="sudo -n"
  echo "run.sh: installing system packages: ${apt_need[*]}"
  $sudo apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -qq "${apt_need[@]}"
fi

if [ ! -x .venv/bin/python ]; then
  "$PY" -m venv .venv
fi
.venv/bin/python -m pip install -q --disable-pip-version-check --upgrade pip
.venv/bin/python -m pip install -q --disable-pip-version-check -e ".[test]"

if [ "$job" = main ]; then
  # seed 000 on the embedded emulated rig; the report lands in out/container-state/report.md
  exec .venv/bin/touchstack run container-state "$@"
fi

# pytest exits 5 when it collected no test: that is a failure here, as is any other non-zero status.
set +e
.venv/bin/python -m pytest -q "$@"
rc=$?
set -e
if [ $rc -eq 5 ]; then echo "run.sh: no tests were collected — failing" >&2; exit 1; fi
exit $rc
