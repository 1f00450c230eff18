#!/usr/bin/env bash
# The whole test suite. The replay page's test drives a real headless Chromium (Debian's
# package), which a fresh machine lacks: install it first if it is not there.
set -euo pipefail
cd "$(dirname "$0")/.."
if [ ! -x /usr/bin/chromium ]; then
  echo "test.sh: installing chromium (Debian package) for the replay page's browser test" >&2
  if [ "$(id -u)" -eq 0 ]; then SUDO=""; else SUDO="sudo"; fi
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium >/dev/null
fi
exec cargo test --workspace "$@"
