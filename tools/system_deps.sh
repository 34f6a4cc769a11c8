#!/bin/sh
# Make sure the Debian packages named on the command line (chromium, npm) are installed.
# Missing ones are installed with apt-get when we run as root; otherwise print the one
# command to run and fail, so `make test` stops in its first seconds.
missing=""
for pkg in "$@"; do
  command -v "$pkg" >/dev/null 2>&1 || missing="$missing $pkg"
done
[ -z "$missing" ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Debian packages:$missing (apt-get)"
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $missing >/dev/null && exit 0
  echo "apt-get could not install$missing" >&2
  exit 1
fi
echo "missing Debian packages:$missing -- run:  sudo apt-get install -y$missing" >&2
exit 1
