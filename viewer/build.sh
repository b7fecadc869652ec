#!/usr/bin/env bash
# Regenerate viewer/bundle/ (committed) from viewer/src/ and the locked three.js.
set -euo pipefail
cd "$(dirname "$0")"
npm ci --no-audit --no-fund --silent
node build.mjs "$@"
