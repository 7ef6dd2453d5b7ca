#!/usr/bin/env bash
# ctest compose_config: Debian's docker-compose validates deploy/'s compose files and their
# variants (no Docker engine needed for `config`); exit 77 (skipped) without docker-compose.
set -euo pipefail

deploy=$(cd "$(dirname "${BASH_SOURCE[0]}")/../../deploy" && pwd)
command -v docker-compose >/dev/null || {
  echo "docker-compose is not installed (deploy/cell deps installs it): skipped"
  exit 77
}
cd "$deploy"
set -x
docker-compose -f docker-compose.yml config -q
docker-compose -f docker-compose.yml --profile sim config -q
docker-compose -f docker-compose.yml -f docker-compose.bridge.yml --profile sim config -q
for cell in two-cells/cell-1.env two-cells/cell-2.env; do
  docker-compose --env-file "$cell" -f docker-compose.yml --profile sim config -q
done
