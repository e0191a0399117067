#!/bin/sh
# Install (if missing) and start the machine's PostgreSQL 15 cluster, and create the test role and database.
# Idempotent: safe to run again while the cluster is already up.
# Afterwards:  export BABBLELAB_TEST_POSTGRES_URL=postgresql+psycopg://babblelab:babblelab@127.0.0.1:5432/babblelab_test
set -eu

VERSION=15
CLUSTER=main
ROLE=babblelab
PASSWORD=babblelab
DB=babblelab_test

# A machine without PostgreSQL gets Debian's (its package makes and starts the main cluster).
if ! command -v pg_lsclusters >/dev/null 2>&1 || [ ! -d "/etc/postgresql/$VERSION/$CLUSTER" ]; then
    sh "$(dirname "$0")/apt-install.sh" "postgresql-$VERSION"
fi
if ! pg_lsclusters -h | awk -v v="$VERSION" -v c="$CLUSTER" '$1==v && $2==c {print $4}' | grep -q online; then
    pg_ctlcluster "$VERSION" "$CLUSTER" start
fi

# Wait (bounded) until the server accepts connections.
i=0
until su postgres -c "pg_isready -q -h 127.0.0.1 -p 5432"; do
    i=$((i + 1))
    if [ "$i" -gt 30 ]; then echo "PostgreSQL did not become ready" >&2; exit 1; fi
    sleep 1
done

psql_admin() { su postgres -c "psql -v ON_ERROR_STOP=1 -qtA -c \"$1\""; }

# SUPERUSER so the tests can create and drop one scratch database per test.
if [ "$(psql_admin "SELECT 1 FROM pg_roles WHERE rolname='$ROLE'")" != "1" ]; then
    psql_admin "CREATE ROLE $ROLE LOGIN PASSWORD '$PASSWORD' SUPERUSER"
fi
if [ "$(psql_admin "SELECT 1 FROM pg_database WHERE datname='$DB'")" != "1" ]; then
    psql_admin "CREATE DATABASE $DB OWNER $ROLE"
fi

echo "postgresql+psycopg://$ROLE:$PASSWORD@127.0.0.1:5432/$DB"
