"""Encoders behind `app.embedders.loading.load_embedder`, all with one interface: `.name`, `.dim` and
`.encode(texts) -> (n, dim)` float32 rows of unit length.

- `openvino.OpenVINOEmbedder`: the local sentence-transformers model exported once to OpenVINO.
- `remote.RemoteEmbedder`: any OpenAI-compatible `/v1/embeddings` endpoint.
- `batcher.MicroBatcher`: wraps any of them (or the torch `app.embedders.loading.Embedder`) so that
  concurrent callers share encoder calls.
"""
