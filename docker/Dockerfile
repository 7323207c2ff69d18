# exemplar API / worker image. Build from the repository root:
#   docker build -f docker/Dockerfile -t exemplar .
FROM python:3.11-slim
RUN apt-get update && apt-get install -y --no-install-recommends build-essential cmake bubblewrap \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /srv/exemplar
COPY pyproject.toml README.md alembic.ini ./
COPY app ./app
COPY migrations ./migrations
# Put the CPU build of torch 2.13.0 (a .whl) in docker/wheels/ first: from PyPI alone pip would
# take a multi-GB CUDA build.
COPY docker/wheels/ /wheels/
RUN pip install --no-cache-dir --find-links /wheels torch==2.13.0 \
    && pip install --no-cache-dir --find-links /wheels .
ENV EXEMPLAR_HOST=0.0.0.0 HF_HUB_OFFLINE=1
EXPOSE 8000
COPY docker/entrypoint.sh /entrypoint.sh
ENTRYPOINT ["/entrypoint.sh"]
CMD ["serve"]
