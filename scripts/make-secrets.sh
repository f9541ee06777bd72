#!/usr/bin/env bash
# Write fresh tokens for docker-compose.yml into secrets/ (kept out of git; files readable by the
# owner only): secrets/orchestrator_tokens, the task API's one client 'operator', and
# secrets/service_tokens, the orchestrator's token at the planner, detector and sim.
# An existing file is left as it is. Prints the operator's token for the dashboard and clients.
# The containers run as uid 1000 and read the files as they are on the host: where the user running
# this is another uid, give uid 1000 read access (chown 1000 secrets/*).
set -euo pipefail
cd "$(dirname "$0")/.."
umask 077
mkdir -p secrets
token() { python3 -c 'import secrets; print(secrets.token_urlsafe(32))'; }
[ -e secrets/orchestrator_tokens ] || echo "operator:$(token)" > secrets/orchestrator_tokens
[ -e secrets/service_tokens ] || echo "orchestrator:$(token)" > secrets/service_tokens
echo "task API token (client 'operator'): $(cut -d: -f2- secrets/orchestrator_tokens | head -1)"
