#!/usr/bin/env bash
# Set up a fresh Debian/Ubuntu machine and start the dashboard on the embedded data.
# Idempotent: installs only what is missing. `./setup.sh --no-start` sets up without starting the
# dashboard (what .ci/run does); other arguments go to `streamlit run`.
set -euo pipefail
cd "$(dirname "$0")"

start=true
if [ "${1:-}" = "--no-start" ]; then
  start=false
  shift
fi

as_root() {
  if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo "$@"; fi
}

# Debian packages. Chromium serves PNG export and the browser tests, which drive /usr/bin/chromium
# itself (a snap chromium elsewhere on PATH does not count).
if [ ! -x /usr/bin/chromium ]; then
  export DEBIAN_FRONTEND=noninteractive
  as_root apt-get update -qq
  as_root apt-get install -y -qq chromium >/dev/null
fi

# Python packages: the runtime and the development tools (requirements-dev.txt includes requirements.txt).
python -m pip install -q --disable-pip-version-check --root-user-action=ignore -r requirements-dev.txt

if "$start"; then
  exec python -m streamlit run app.py "$@"
fi
