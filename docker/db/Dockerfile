# syntax=docker/dockerfile:1
# PostgreSQL with pgvector, for machines that cannot pull pgvector/pgvector:pg16 (compose's
# default db image). Debian 12's PostgreSQL 15, and pgvector compiled against it from the
# source Debian ships in its `pgvector` source package (bookworm has no pgvector package; the
# newer release's source builds on it unchanged). Build from the repository root:
#   podman build --format docker --network=host --build-arg BASE=localhost/debian-base:bookworm \
#       -f docker/db/Dockerfile -t localhost/exemplar-db:pg15 .
# Environment and volume as in the official postgres image: POSTGRES_USER, POSTGRES_PASSWORD,
# POSTGRES_DB, data in /var/lib/postgresql/data.
ARG BASE=debian:bookworm-slim
ARG PG_MAJOR=15
ARG PGVECTOR_SUITE=trixie

FROM ${BASE} AS pgvector
ARG PG_MAJOR
ARG PGVECTOR_SUITE
RUN set -eux; export DEBIAN_FRONTEND=noninteractive; \
    echo "deb-src http://deb.debian.org/debian ${PGVECTOR_SUITE} main" > /etc/apt/sources.list.d/pgvector-src.list; \
    mkdir -p /etc/postgresql-common; echo "create_main_cluster = false" > /etc/postgresql-common/createcluster.conf; \
    apt-get update; \
    apt-get install -y --no-install-recommends postgresql-server-dev-${PG_MAJOR} build-essential dpkg-dev ca-certificates; \
    mkdir /src; cd /src; apt-get source --download-only pgvector; \
    tar -xf pgvector_*.orig.tar.*; cd pgvector-*/; \
    make OPTFLAGS="" PG_CONFIG=/usr/lib/postgresql/${PG_MAJOR}/bin/pg_config; \
    make install DESTDIR=/out PG_CONFIG=/usr/lib/postgresql/${PG_MAJOR}/bin/pg_config; \
    find /out -type f | sort

FROM ${BASE}
ARG PG_MAJOR
RUN set -eux; export DEBIAN_FRONTEND=noninteractive; \
    mkdir -p /etc/postgresql-common; echo "create_main_cluster = false" > /etc/postgresql-common/createcluster.conf; \
    apt-get update; apt-get install -y --no-install-recommends postgresql-${PG_MAJOR}; \
    rm -rf /var/lib/apt/lists/*; \
    install -d -o postgres -g postgres -m 700 /var/lib/postgresql/data; \
    install -d -o postgres -g postgres /var/run/postgresql
COPY --from=pgvector /out/usr/ /usr/
COPY docker/db/entrypoint.sh /usr/local/bin/db-entrypoint
ENV PATH=/usr/lib/postgresql/${PG_MAJOR}/bin:$PATH \
    PGDATA=/var/lib/postgresql/data \
    LANG=C.UTF-8
USER postgres
VOLUME /var/lib/postgresql/data
EXPOSE 5432
HEALTHCHECK --interval=5s --timeout=5s --start-period=30s --retries=10 \
    CMD pg_isready -h 127.0.0.1 -U "${POSTGRES_USER:-postgres}" -d "${POSTGRES_DB:-${POSTGRES_USER:-postgres}}"
# postgres shuts down fast (no new connections, running transactions rolled back) on SIGINT.
STOPSIGNAL SIGINT
ENTRYPOINT ["/usr/local/bin/db-entrypoint"]
CMD ["postgres"]
