#!/usr/bin/env bash
# The live view's browser tests drive a headless Chromium through Playwright. Playwright's own
# browser download is not reachable everywhere, so Debian's chromium serves: installed here when
# it is missing and this is a Debian machine we may install on (root, apt-get). Anywhere else
# the browser tests skip and say why; nothing else depends on it.
set -u
if command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
  exit 0
fi
if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
  echo "installing Debian's chromium for the live view's browser tests (apt-get)" >&2
  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null 2>&1 \
    || echo "chromium could not be installed: the browser tests will skip" >&2
else
  echo "no chromium and no root apt-get here: the live view's browser tests will skip" >&2
fi
exit 0
