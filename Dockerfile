# arcball-render: the HTTP service, its Dask workers and scheduler all run from this image.
# Untested here (no Docker engine on the development machines); see the README.
FROM python:3.11-slim-bookworm

# Mitsuba's llvm_ad_rgb variant needs LLVM 19 (Debian's 14 and 15 crash Dr.Jit).
RUN apt-get update \
    && apt-get install -y --no-install-recommends libllvm19 \
    && rm -rf /var/lib/apt/lists/*
ENV DRJIT_LIBLLVM_PATH=/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1 \
    ARCBALL_SCENES_DIR=/app/scenes \
    ARCBALL_WEB_DIR=/app/clients/web \
    PYTHONUNBUFFERED=1

WORKDIR /app
COPY pyproject.toml README.md ./
COPY service service
COPY clients clients
COPY scenes scenes
# The synchronous client is made from the asynchronous one at build time (see the Makefile).
RUN python clients/arcball_client/_build/make_sync.py \
    && pip install --no-cache-dir .

# The server's job state (SQLite), and its artifacts unless --store names a bucket; workers
# need no volume: they read and write the store.
VOLUME /data
EXPOSE 8000
CMD ["arcball-render", "serve", "--host", "0.0.0.0", "--port", "8000", "--data-dir", "/data"]
