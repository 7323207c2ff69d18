services:
  db:
    image: postgres:15
    environment: {POSTGRES_USER: exemplar, POSTGRES_PASSWORD: exemplar, POSTGRES_DB: exemplar}
  api:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["serve"]
    environment:
      EXEMPLAR_DATABASE_URL: postgresql+psycopg://exemplar:exemplar@db/exemplar
      EXEMPLAR_LLM_BASE_URL: ${EXEMPLAR_LLM_BASE_URL:-}
    ports: ["8000:8000"]
    depends_on: [db]
  worker:
    build: {context: .., dockerfile: docker/Dockerfile}
    command: ["worker"]
    environment:
      EXEMPLAR_DATABASE_URL: postgresql+psycopg://exemplar:exemplar@db/exemplar
    depends_on: [db]
