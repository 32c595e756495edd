#!/usr/bin/env bash
# System packages the tests use: headless Chromium for the report test, the Sweet Home 3D
# catalogue for the asset rebuild test. Installed only when missing and when we are root.
set -u
need=()
command -v chromium >/dev/null 2>&1 || need+=(chromium)
command -v chromedriver >/dev/null 2>&1 || need+=(chromium-driver)
if [ ${#need[@]} -gt 0 ]; then
  if [ "$(id -u)" = "0" ] && command -v apt-get >/dev/null 2>&1; then
    echo "installing ${need[*]} for the browser tests"
    (apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q "${need[@]}") >/dev/null 2>&1 \
      || echo "could not install ${need[*]}; the browser tests will be skipped"
  else
    echo "missing ${need[*]}; the browser tests will be skipped (install them to run them)"
  fi
fi
exit 0
