openapi: 3.1.0
info:
  title: exemplar
  description: Stores few-shot code examples with precomputed embeddings, augments them with an LLM, selects
    the few that fit each question, and executes the code an LLM returns in a sandbox or a simulated tabletop.
  version: 0.1.0
paths:
  /healthz:
    get:
      tags:
      - health
      summary: Get Health
      description: The process is alive (no dependency checked).
      operationId: get_health
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/AliveOut'
  /readyz:
    get:
      tags:
      - health
      summary: Get Readiness
      description: 'Ready when the database answers and the embedder is loaded; lists each component (the

        LLM with the endpoint this process calls) and the workers seen lately with theirs.'
      operationId: get_readiness
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ReadyOut'
        '503':
          description: a dependency is not ready
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ReadyOut'
  /metrics:
    get:
      tags:
      - health
      summary: Get Metrics
      description: 'Request latency by route and status, LLM calls, tokens and cache hits by role, sandbox

        runs by outcome (this process), and jobs by kind and state with the oldest queued job''s age

        (from the database). Open unless EXEMPLAR_METRICS_REQUIRE_KEY is set.'
      operationId: get_metrics
      responses:
        '200':
          description: Prometheus text exposition format 0.0.4
          content:
            text/plain:
              schema:
                type: string
      security:
      - bearer: []
      - apiKey: []
  /v1/pools:
    get:
      tags:
      - pools
      summary: List Pools
      operationId: list_pools
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PoolList'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      security:
      - bearer: []
      - apiKey: []
    post:
      tags:
      - pools
      summary: Create Pool
      operationId: create_pool
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PoolIn'
        required: true
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PoolOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: a pool of that name exists
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      security:
      - bearer: []
      - apiKey: []
  /v1/pools/{name}:
    get:
      tags:
      - pools
      summary: Get Pool
      operationId: get_pool
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PoolOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    delete:
      tags:
      - pools
      summary: Delete Pool
      operationId: delete_pool
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      responses:
        '204':
          description: Successful Response
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    patch:
      tags:
      - review
      summary: Change a pool's options (require_approval, description)
      operationId: update_pool
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/PoolPatch'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/PoolOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/import:
    post:
      tags:
      - pools
      summary: Import a file (JSONL, JSON list, PoT prompt records or a CaP prompt) into a pool
      description: 'Every record''s answer is checked against the pool''s domain first (math: the program
        runs

        in the sandbox and sets `ans`; tabletop: it parses; python: the pool''s answer_check). Those

        that fail are listed in `rejected` with their line and reason, and not stored.

        `dry_run=true` reports the same and stores nothing. At most EXEMPLAR_MAX_IMPORT_BYTES and

        EXEMPLAR_MAX_IMPORT_RECORDS (413). The file is validated whole, then written in batches,

        each its own transaction: an import that stops (after EXEMPLAR_IMPORT_TIMEOUT_S: 413, or

        when the client goes away) keeps the batches written, and the same file sent again reports

        them as duplicates.'
      operationId: import_examples
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: format
        in: query
        required: false
        schema:
          enum:
          - auto
          - jsonl
          - json
          - cap
          type: string
          description: the file's format; auto tells JSONL, a JSON list and a CaP prompt apart
          default: auto
          title: Format
        description: the file's format; auto tells JSONL, a JSON list and a CaP prompt apart
      - name: dry_run
        in: query
        required: false
        schema:
          type: boolean
          description: 'Check and report only: nothing is stored'
          default: false
          title: Dry Run
        description: 'Check and report only: nothing is stored'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ImportOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: A dependency is not available yet; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      requestBody:
        required: true
        content:
          text/plain:
            schema:
              type: string
          application/x-ndjson:
            schema:
              type: string
          application/octet-stream:
            schema:
              type: string
              format: binary
  /v1/pools/{name}/export:
    get:
      tags:
      - pools
      summary: Export a pool as JSONL (import reads it back)
      operationId: export_pool
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      responses:
        '200':
          description: Successful Response
          content:
            application/x-ndjson:
              schema:
                type: string
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/reembed:
    post:
      tags:
      - pools
      summary: Rebuild a pool's vectors with this service's encoder (a job)
      description: 'Queues a job (kind `reembed`) that recomputes every example''s question, answer and

        concepts vectors with the workers'' encoder, then in one transaction writes them and records

        the encoder''s model and dimension on the pool: selections see the old vectors or the new

        ones, never a mix. Poll GET /v1/jobs/{id} (progress `done` / `total`).'
      operationId: reembed_pool
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: no such pool
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/examples:
    post:
      tags:
      - examples
      summary: Add Examples
      description: 'In a python pool each example must pass the pool''s answer_check (422 naming the first

        that does not); other domains store what they are given (imports are checked).'
      operationId: add_examples
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ExampleBatchIn'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/AddExamplesOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: a concurrent request added some of these examples; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: A dependency is not available yet; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    get:
      tags:
      - examples
      summary: List Examples
      operationId: list_examples
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: origin
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - seed
            - augmented
            type: string
          - type: 'null'
          title: Origin
      - name: q
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 1000
          - type: 'null'
          description: Only examples whose question contains this text (case-insensitive)
          title: Q
        description: Only examples whose question contains this text (case-insensitive)
      - name: metadata
        in: query
        required: false
        schema:
          type: array
          items:
            type: string
          description: key:value, repeatable (all must match)
          default: []
          title: Metadata
        description: key:value, repeatable (all must match)
      - name: cursor
        in: query
        required: false
        schema:
          anyOf:
          - type: string
          - type: 'null'
          title: Cursor
      - name: limit
        in: query
        required: false
        schema:
          anyOf:
          - type: integer
            maximum: 500
            minimum: 1
          - type: 'null'
          title: Limit
      - name: include_embeddings
        in: query
        required: false
        schema:
          type: boolean
          default: false
          title: Include Embeddings
      - name: review_state
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - seed
            - pending
            - approved
            - rejected
            type: string
          - type: 'null'
          title: Review State
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ExamplePage'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/examples/{example_id}:
    get:
      tags:
      - examples
      summary: Get Example
      operationId: get_example
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: example_id
        in: path
        required: true
        schema:
          type: integer
          maximum: 2147483647
          minimum: 1
          description: The example's id
          title: Example Id
        description: The example's id
      - name: include_embeddings
        in: query
        required: false
        schema:
          type: boolean
          default: false
          title: Include Embeddings
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ExampleOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    delete:
      tags:
      - examples
      summary: Delete Example
      operationId: delete_example
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: example_id
        in: path
        required: true
        schema:
          type: integer
          maximum: 2147483647
          minimum: 1
          description: The example's id
          title: Example Id
        description: The example's id
      responses:
        '204':
          description: Successful Response
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    patch:
      tags:
      - review
      summary: Edit an example or set its review state
      description: 'A new question, passage or answer is embedded again; a new answer, expected_output
        or

        metadata is checked against the pool''s domain first (422 with the reason when it fails:

        nothing changes). Every change is kept in the example''s history (GET .../events).'
      operationId: update_example
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: example_id
        in: path
        required: true
        schema:
          type: integer
          maximum: 2147483647
          minimum: 1
          description: The example's id
          title: Example Id
        description: The example's id
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ExamplePatch'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ExampleOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: the edit makes it a copy of another example
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: A dependency is not available yet; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/execute:
    post:
      tags:
      - execute
      summary: Run a Python program in the sandbox
      description: 'Runs `code` in a fresh sandboxed process. A program that fails, times out or is stopped

        is still a 200, with `error` set: the request was fine, the program was not.


        With `"kind": "tabletop"` the robot program runs in the simulator as a job: 202 with the

        job (its result, renders and status at /v1/jobs/{id}), or with `?wait=true` 201 with the

        finished job when it finishes within the wait. 200 is always the python `ExecuteOut`.'
      operationId: execute_program
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: wait
        in: query
        required: false
        schema:
          type: boolean
          description: 'kind "tabletop": wait for the job to finish (up to wait_s) and answer 201 with
            it'
          default: false
          title: Wait
        description: 'kind "tabletop": wait for the job to finish (up to wait_s) and answer 201 with it'
      - name: wait_s
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            minimum: 0
            maximum: 30.0
          - type: 'null'
          description: 'With wait=true: the longest wait in seconds, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S
            (the schema''s maximum; default: that setting)'
          title: Wait S
        description: 'With wait=true: the longest wait in seconds, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S
          (the schema''s maximum; default: that setting)'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              oneOf:
              - $ref: '#/components/schemas/ExecuteIn'
              - $ref: '#/components/schemas/TabletopExecuteIn'
              title: Body
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ExecuteOut'
        '201':
          description: 'kind "tabletop" with wait=true: the job, finished within the wait (succeeded,
            failed or cancelled)'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '202':
          description: 'kind "tabletop": the job, queued or running; poll GET /v1/jobs/{id}'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: the sandbox could not be started
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/jobs:
    get:
      tags:
      - jobs
      summary: The newest jobs, and how many are in each state
      operationId: list_jobs
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: status
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - queued
            - running
            - succeeded
            - failed
            - cancelled
            type: string
          - type: 'null'
          title: Status
      - name: kind
        in: query
        required: false
        schema:
          anyOf:
          - enum:
            - tabletop
            - augment
            - solve
            - reembed
            type: string
          - type: 'null'
          title: Kind
      - name: limit
        in: query
        required: false
        schema:
          type: integer
          maximum: 500
          minimum: 1
          default: 50
          title: Limit
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobList'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/jobs/{job_id}:
    get:
      tags:
      - jobs
      summary: Get Job
      operationId: get_job
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: wait_s
        in: query
        required: false
        schema:
          type: number
          minimum: 0
          description: Wait up to this long for the job to finish, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S
            (the schema's maximum)
          default: 0.0
          title: Wait S
          maximum: 30.0
        description: Wait up to this long for the job to finish, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S (the
          schema's maximum)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/jobs/{job_id}/images/{name}:
    get:
      tags:
      - jobs
      summary: Get Job Image
      operationId: get_job_image
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      - name: name
        in: path
        required: true
        schema:
          type: string
          title: Name
      responses:
        '200':
          description: The PNG
          content:
            image/png:
              schema:
                type: string
                format: binary
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/jobs/{job_id}/cancel:
    post:
      tags:
      - jobs
      summary: Cancel Job
      operationId: cancel_job
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: the job already finished
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/jobs/{job_id}/retry:
    post:
      tags:
      - jobs
      summary: Run a failed job once more
      description: 'Queues a failed job again with one more attempt allowed; it runs as soon as a worker
        is

        free. Its `history` keeps the attempts before (and their errors).'
      operationId: retry_job
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: job_id
        in: path
        required: true
        schema:
          type: string
          title: Job Id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: the job has not failed
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/augment:
    post:
      tags:
      - augment
      summary: Augment a pool's examples with the LLM (a job)
      description: 'Queues a job that runs the paper''s three stages over the pool''s seed examples (or

        `example_ids`): stage 1 rephrases the question and infers its answer, stage 2 answers the

        refined question from other examples, stage 3 extends the answer program by one step and

        writes its question, `iterations` times. Each candidate must pass consistency checking

        (same executed output, similar steps) to be stored, with origin `augmented`, its parent,

        stage and iteration. Poll GET /v1/jobs/{id}: progress has examples_done / examples_total,

        accepted and rejected; the result lists the accepted examples and every rejection with the

        check that failed. Cancel with POST /v1/jobs/{id}/cancel. Running it again stores nothing

        twice.'
      operationId: augment_pool
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/AugmentIn'
        required: true
      responses:
        '202':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: no such pool
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: bad stages, iterations, retries or example_ids
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      security:
      - bearer: []
      - apiKey: []
  /v1/llm/stats:
    get:
      tags:
      - llm
      summary: Get Llm Stats
      description: Token accounting and cache counters from the database (all replicas and workers).
      operationId: get_llm_stats
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: tag
        in: query
        required: false
        schema:
          anyOf:
          - type: string
            maxLength: 100
          - type: 'null'
          description: Only calls made with this tag (a job or benchmark run id)
          title: Tag
        description: Only calls made with this tag (a job or benchmark run id)
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/LLMStatsOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/select:
    post:
      tags:
      - select
      summary: Select the few-shot examples for a question
      operationId: select_examples
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SelectIn'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SelectOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: A dependency is not available yet; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      security:
      - bearer: []
      - apiKey: []
  /v1/select:batch:
    post:
      tags:
      - select
      summary: Select the few-shot examples for many questions (one encoder call)
      description: 'Each question gets what POST /v1/select would answer for it with the same pool, strategy

        and knobs; the pool is read once and every question''s texts are embedded in one call.'
      operationId: select_examples_batch
      requestBody:
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SelectBatchIn'
        required: true
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SelectBatchOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: A dependency is not available yet; retry
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
      security:
      - bearer: []
      - apiKey: []
  /v1/solve:
    post:
      tags:
      - solve
      summary: 'Solve a question: select, prompt, generate, run, retry'
      description: 'Selects the pool''s examples for the question (`strategy`, `select` knobs), renders
        the

        pool''s prompt, asks the LLM for a program and runs it: math in the sandbox, now; robot code

        in the simulator, as a `solve` job that a worker runs (202 + job, or `?wait=true`). With

        `retries`, a program that crashes, times out, sets no `ans` or fails its task''s check goes

        back to the LLM with its error; every try is in `tries`, every step''s cost in `steps`.'
      operationId: solve_question
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: wait
        in: query
        required: false
        schema:
          type: boolean
          description: 'tabletop: wait for the solve job (up to wait_s) and answer 200 with the finished
            solve'
          default: false
          title: Wait
        description: 'tabletop: wait for the solve job (up to wait_s) and answer 200 with the finished
          solve'
      - name: wait_s
        in: query
        required: false
        schema:
          anyOf:
          - type: number
            minimum: 0
            maximum: 30.0
          - type: 'null'
          description: 'With wait=true: the longest wait in seconds, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S
            (the schema''s maximum; default: that setting)'
          title: Wait S
        description: 'With wait=true: the longest wait in seconds, at most EXEMPLAR_JOB_WAIT_TIMEOUT_S
          (the schema''s maximum; default: that setting)'
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/SolveIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/SolveOut'
        '202':
          description: 'tabletop: the `solve` job, queued or running; poll GET /v1/jobs/{id} (its result
            is this endpoint''s 200 body)'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/JobOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: 'tabletop with wait=true: the solve job was cancelled (`job_id` names it)'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '502':
          description: the LLM failed (bad answer, refused request) or the solve job failed (`job_id`
            names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '503':
          description: the LLM or the sandbox is not available
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '504':
          description: the LLM did not answer in time
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/review:
    post:
      tags:
      - review
      summary: Approve or reject many examples at once
      operationId: review_examples
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/ReviewIn'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ReviewOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/pools/{name}/examples/{example_id}/events:
    get:
      tags:
      - review
      summary: 'An example''s history: who changed what, when'
      operationId: example_events
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: name
        in: path
        required: true
        schema:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          description: The pool's name
          title: Name
        description: The pool's name
      - name: example_id
        in: path
        required: true
        schema:
          type: integer
          maximum: 2147483647
          minimum: 1
          description: The example's id
          title: Example Id
        description: The example's id
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/EventPage'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: Not found
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/keys:
    post:
      tags:
      - keys
      summary: Create an API key (shown once)
      operationId: create_key
      security:
      - bearer: []
      - apiKey: []
      requestBody:
        required: true
        content:
          application/json:
            schema:
              $ref: '#/components/schemas/KeyIn'
      responses:
        '201':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/NewKeyOut'
        '400':
          description: The body is not valid JSON
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '413':
          description: 'The body is too large: more bytes than EXEMPLAR_MAX_BODY_BYTES (an import file:
            EXEMPLAR_MAX_IMPORT_BYTES), JSON nested deeper than EXEMPLAR_MAX_JSON_DEPTH or holding more
            values than EXEMPLAR_MAX_JSON_VALUES, or an import of more records than EXEMPLAR_MAX_IMPORT_RECORDS'
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
    get:
      tags:
      - keys
      summary: List API keys (ids and scopes, never keys)
      operationId: list_keys
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: include_revoked
        in: query
        required: false
        schema:
          type: boolean
          default: false
          title: Include Revoked
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/KeyList'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
  /v1/keys/{key_id}:
    delete:
      tags:
      - keys
      summary: Revoke an API key
      description: 'Revokes another key; a key cannot revoke itself over the API (an admin would lock
        itself

        out): use another admin key, or `exemplar keys revoke`. Only the id: a whole key in a URL

        is refused (400) before any route runs, since URLs end up in proxies'' and servers'' logs.'
      operationId: revoke_key
      security:
      - bearer: []
      - apiKey: []
      parameters:
      - name: key_id
        in: path
        required: true
        schema:
          type: string
          pattern: ^[0-9a-f]{12}$
          description: 'the key''s id: the 12 hex digits after `exk_` (never the whole key)'
          title: Key Id
        description: 'the key''s id: the 12 hex digits after `exk_` (never the whole key)'
      responses:
        '200':
          description: Successful Response
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/KeyOut'
        '401':
          description: no API key, or one that is unknown or revoked
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '403':
          description: the API key's scope does not allow this operation
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '404':
          description: no such key
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '409':
          description: the key making the request
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '422':
          description: A field is invalid (`field` names it)
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
        '429':
          description: too many requests for this key (see Retry-After), or too many of its jobs queued
            or running
          content:
            application/json:
              schema:
                $ref: '#/components/schemas/ErrorOut'
components:
  schemas:
    AddExamplesOut:
      properties:
        created:
          items:
            $ref: '#/components/schemas/ExampleOut'
          type: array
          title: Created
        duplicates:
          items:
            $ref: '#/components/schemas/DuplicateOut'
          type: array
          title: Duplicates
      type: object
      required:
      - created
      - duplicates
      title: AddExamplesOut
    AliveOut:
      properties:
        status:
          type: string
          const: ok
          title: Status
      type: object
      required:
      - status
      title: AliveOut
    AugmentIn:
      properties:
        pool:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          title: Pool
          description: The pool whose examples to augment
        example_ids:
          anyOf:
          - items:
              type: integer
              maximum: 2147483647.0
              minimum: 1.0
            type: array
            minItems: 1
          - type: 'null'
          title: Example Ids
          description: 'Augment these examples (default: every example of origin seed)'
        stages:
          items:
            type: integer
            enum:
            - 1
            - 2
            - 3
          type: array
          minItems: 1
          title: Stages
          description: '1: rephrase; 2: answer from other examples; 3: modify the answer and write its
            question'
          default:
          - 1
          - 2
          - 3
        iterations:
          type: integer
          minimum: 1.0
          title: Iterations
          description: Stage 3 iterations T, each building on the last (at most EXEMPLAR_AUGMENT_MAX_ITERATIONS)
          default: 1
        retries:
          type: integer
          minimum: 0.0
          title: Retries
          description: Tries after the first, per stage and iteration (at most EXEMPLAR_AUGMENT_MAX_RETRIES)
          default: 2
      additionalProperties: false
      type: object
      required:
      - pool
      title: AugmentIn
    BatchQuestion:
      properties:
        question:
          type: string
          maxLength: 100000
          minLength: 1
          title: Question
          description: The test question.
        passage:
          anyOf:
          - type: string
            maxLength: 100000
          - type: 'null'
          title: Passage
          description: Context of the question (SVAMP passage, CaP `objects = [...]`).
      additionalProperties: false
      type: object
      required:
      - question
      title: BatchQuestion
    CacheOut:
      properties:
        entries:
          type: integer
          title: Entries
          description: Completions stored in llm_cache
        hits:
          type: integer
          title: Hits
          description: Times a stored completion was served instead of a call
      type: object
      required:
      - entries
      - hits
      title: CacheOut
    ChosenOut:
      properties:
        id:
          type: integer
          title: Id
        position:
          type: integer
          title: Position
          description: 0-based position in the prompt.
        question:
          type: string
          title: Question
        answer:
          type: string
          title: Answer
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
        origin:
          type: string
          title: Origin
        score:
          type: number
          title: Score
          description: w . m
        metrics:
          $ref: '#/components/schemas/MetricsOut'
      type: object
      required:
      - id
      - position
      - question
      - answer
      - passage
      - origin
      - score
      - metrics
      title: ChosenOut
    DuplicateOut:
      properties:
        index:
          type: integer
          title: Index
          description: Position of the duplicate in the submitted batch.
        existing_id:
          anyOf:
          - type: integer
          - type: 'null'
          title: Existing Id
          description: 'The example it duplicates (None: an earlier item of the same batch).'
      type: object
      required:
      - index
      - existing_id
      title: DuplicateOut
    EmbeddingInfo:
      properties:
        model:
          type: string
          title: Model
        dim:
          type: integer
          title: Dim
        question:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Question
        answer:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Answer
      type: object
      required:
      - model
      - dim
      title: EmbeddingInfo
    ErrorOut:
      properties:
        detail:
          type: string
          title: Detail
          description: What is wrong and what to do about it
        field:
          anyOf:
          - type: string
          - type: 'null'
          title: Field
          description: The request field at fault (dotted path), or null
        errors:
          anyOf:
          - items:
              $ref: '#/components/schemas/FieldErrorOut'
            type: array
          - type: 'null'
          title: Errors
          description: '422 from request validation: every problem (first 50)'
      type: object
      required:
      - detail
      - field
      title: ErrorOut
      description: The body of every 4xx (and 5xx) answer.
    EventOut:
      properties:
        id:
          type: integer
          title: Id
        example_id:
          anyOf:
          - type: integer
          - type: 'null'
          title: Example Id
        actor:
          type: string
          title: Actor
          description: 'Who: ''key <id>'', ''anonymous (<address>)'', ''job <id>'', ...'
        action:
          type: string
          enum:
          - created
          - edited
          - approved
          - rejected
          - pending
          - seed
          - deleted
          title: Action
        changes:
          additionalProperties: true
          type: object
          title: Changes
          description: '{field: {"from": old, "to": new}}'
        reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Reason
        created_at:
          type: string
          format: date-time
          title: Created At
      type: object
      required:
      - id
      - example_id
      - actor
      - action
      - changes
      - reason
      - created_at
      title: EventOut
    EventPage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/EventOut'
          type: array
          title: Items
      type: object
      required:
      - items
      title: EventPage
    ExampleBatchIn:
      properties:
        examples:
          items:
            $ref: '#/components/schemas/ExampleIn'
          type: array
          minItems: 1
          title: Examples
      additionalProperties: false
      type: object
      required:
      - examples
      title: ExampleBatchIn
    ExampleIn:
      properties:
        question:
          type: string
          title: Question
          description: 'The question (for CaP: context line + instruction).'
        answer:
          type: string
          title: Answer
          description: 'The answer: code (PoT sets `ans`; CaP calls robot API).'
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
          description: Optional passage/context (SVAMP).
        metadata:
          additionalProperties: true
          type: object
          title: Metadata
        origin:
          type: string
          enum:
          - seed
          - augmented
          title: Origin
          default: seed
        parent_id:
          anyOf:
          - type: integer
            maximum: 2147483647.0
            minimum: 1.0
          - type: 'null'
          title: Parent Id
        stage:
          anyOf:
          - type: integer
            maximum: 3.0
            minimum: 1.0
          - type: 'null'
          title: Stage
        iteration:
          anyOf:
          - type: integer
            maximum: 2147483647.0
            minimum: 0.0
          - type: 'null'
          title: Iteration
        expected_output:
          title: Expected Output
      additionalProperties: false
      type: object
      required:
      - question
      - answer
      title: ExampleIn
    ExampleOut:
      properties:
        id:
          type: integer
          title: Id
        pool:
          type: string
          title: Pool
        question:
          type: string
          title: Question
        answer:
          type: string
          title: Answer
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
        metadata:
          additionalProperties: true
          type: object
          title: Metadata
        origin:
          type: string
          enum:
          - seed
          - augmented
          title: Origin
        parent_id:
          anyOf:
          - type: integer
          - type: 'null'
          title: Parent Id
        stage:
          anyOf:
          - type: integer
          - type: 'null'
          title: Stage
        iteration:
          anyOf:
          - type: integer
          - type: 'null'
          title: Iteration
        complexity:
          type: integer
          title: Complexity
        concepts:
          anyOf:
          - type: string
          - type: 'null'
          title: Concepts
        expected_output:
          title: Expected Output
        embedding:
          $ref: '#/components/schemas/EmbeddingInfo'
        created_at:
          type: string
          format: date-time
          title: Created At
        review_state:
          type: string
          enum:
          - seed
          - pending
          - approved
          - rejected
          title: Review State
          description: seed (imported or added as a seed), pending (augmented, not reviewed), approved
            or rejected; a pool with require_approval selects seed and approved examples only, any pool
            leaves rejected ones out
          default: seed
      type: object
      required:
      - id
      - pool
      - question
      - answer
      - passage
      - metadata
      - origin
      - parent_id
      - stage
      - iteration
      - complexity
      - concepts
      - expected_output
      - embedding
      - created_at
      title: ExampleOut
    ExamplePage:
      properties:
        items:
          items:
            $ref: '#/components/schemas/ExampleOut'
          type: array
          title: Items
        next_cursor:
          anyOf:
          - type: string
          - type: 'null'
          title: Next Cursor
      type: object
      required:
      - items
      - next_cursor
      title: ExamplePage
    ExamplePatch:
      properties:
        question:
          anyOf:
          - type: string
          - type: 'null'
          title: Question
        answer:
          anyOf:
          - type: string
          - type: 'null'
          title: Answer
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
          description: An empty string removes the passage.
        metadata:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Metadata
          description: Replaces the metadata.
        expected_output:
          title: Expected Output
        review_state:
          anyOf:
          - type: string
            enum:
            - seed
            - pending
            - approved
            - rejected
          - type: 'null'
          title: Review State
          description: approved or rejected; pending for an augmented example, seed for a seed example
        reason:
          anyOf:
          - type: string
            maxLength: 2000
          - type: 'null'
          title: Reason
          description: Why (kept in the example's history).
      additionalProperties: false
      type: object
      minProperties: 1
      title: ExamplePatch
      description: 'Fields to change; those left out stay. A changed question, passage or answer is

        embedded again; a changed answer, expected_output or metadata is checked again against the

        pool''s domain (a failing check is a 422 and nothing changes).'
    ExampleUsed:
      properties:
        id:
          type: integer
          title: Id
        position:
          type: integer
          title: Position
          description: 0-based position in the prompt.
        question:
          type: string
          title: Question
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
        origin:
          type: string
          title: Origin
      type: object
      required:
      - id
      - position
      - question
      - origin
      title: ExampleUsed
    ExecuteError:
      properties:
        type:
          type: string
          title: Type
          description: the exception's name, or Timeout, OutputLimitExceeded, SandboxViolation, Killed,
            Crashed, SandboxError
        message:
          type: string
          title: Message
        line:
          anyOf:
          - type: integer
          - type: 'null'
          title: Line
          description: line in the program, when known
      type: object
      required:
      - type
      - message
      title: ExecuteError
    ExecuteIn:
      properties:
        kind:
          type: string
          const: python
          title: Kind
          description: '"python": a program that sets `ans`, run in the sandbox'
          default: python
        code:
          type: string
          maxLength: 100000
          minLength: 1
          title: Code
          description: the program
        timeout_s:
          anyOf:
          - type: number
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Timeout S
          description: wall-clock limit in seconds (default 5, as PoT)
        expected:
          anyOf:
          - type: number
          - type: boolean
          - type: string
          - type: 'null'
          title: Expected
          description: the gold answer; when given, the response has `correct`
        rel_tol:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Rel Tol
          description: also accept answers this relatively close
        use_abs:
          type: boolean
          title: Use Abs
          description: compare abs(ans), as PoT does for SVAMP
          default: false
      additionalProperties: false
      type: object
      required:
      - code
      title: ExecuteIn
    ExecuteOut:
      properties:
        ans:
          title: Ans
          description: '`ans` normalised as PoT''s floatify_ans (float, str, bool, null)'
        stdout:
          type: string
          title: Stdout
        error:
          anyOf:
          - $ref: '#/components/schemas/ExecuteError'
          - type: 'null'
          description: null when the program finished
        duration_ms:
          type: number
          title: Duration Ms
          description: the program's own run time
        correct:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Correct
          description: only when `expected` was sent
      type: object
      required:
      - ans
      - stdout
      - error
      - duration_ms
      title: ExecuteOut
    FieldErrorOut:
      properties:
        field:
          type: string
          title: Field
          description: Dotted path of the offending value, e.g. examples.0.question
        message:
          type: string
          title: Message
        type:
          anyOf:
          - type: string
          - type: 'null'
          title: Type
          description: pydantic's error type, e.g. missing, int_type
      type: object
      required:
      - field
      - message
      - type
      title: FieldErrorOut
    ImportOut:
      properties:
        format:
          type: string
          title: Format
        records:
          type: integer
          title: Records
        created:
          type: integer
          title: Created
          description: 'Examples stored (with dry_run: that would be stored).'
        duplicates:
          type: integer
          title: Duplicates
        header_set:
          type: boolean
          title: Header Set
        rejected:
          items:
            $ref: '#/components/schemas/ImportRejectOut'
          type: array
          title: Rejected
          description: 'Records whose answer failed the domain check (math: runs and sets ans; tabletop:
            parses; python: the pool''s answer_check); not stored.'
        dry_run:
          type: boolean
          title: Dry Run
          default: false
      type: object
      required:
      - format
      - records
      - created
      - duplicates
      - header_set
      title: ImportOut
    ImportRejectOut:
      properties:
        where:
          type: string
          title: Where
          description: 'The record''s place in the file: ''line 3'', ''item 0'', ...'
        question:
          type: string
          title: Question
        reason:
          type: string
          title: Reason
          description: Why the answer failed the pool's domain check.
      type: object
      required:
      - where
      - question
      - reason
      title: ImportRejectOut
    JobAttemptOut:
      properties:
        attempt:
          type: integer
          title: Attempt
        worker_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Worker Id
        outcome:
          type: string
          enum:
          - running
          - succeeded
          - failed
          - retry
          - cancelled
          - released
          - lease_expired
          title: Outcome
        error:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Error
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
      type: object
      required:
      - attempt
      - outcome
      title: JobAttemptOut
      description: 'One attempt at the job: retry (a retryable failure, queued again), released (handed
        back

        at a worker''s shutdown, not counted), lease_expired (its worker stopped heartbeating).'
    JobImageRef:
      properties:
        name:
          type: string
          title: Name
        url:
          type: string
          title: Url
          description: GET it for the PNG
      type: object
      required:
      - name
      - url
      title: JobImageRef
    JobList:
      properties:
        items:
          items:
            $ref: '#/components/schemas/JobSummary'
          type: array
          title: Items
          description: Newest first
        counts:
          additionalProperties:
            type: integer
          type: object
          title: Counts
          description: Jobs per status, over the whole queue
      type: object
      required:
      - items
      - counts
      title: JobList
    JobOut:
      properties:
        id:
          type: string
          title: Id
        kind:
          type: string
          title: Kind
        status:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          - cancelled
          title: Status
        progress:
          additionalProperties: true
          type: object
          title: Progress
        result:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Result
          description: 'The handler''s result; for tabletop: success, error, actions, final_poses, … (see
            docs of app.tabletop.jobs)'
        error:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Error
          description: 'Why the job failed: type, message (and traceback)'
        attempts:
          type: integer
          title: Attempts
        max_attempts:
          type: integer
          title: Max Attempts
        cancel_requested:
          type: boolean
          title: Cancel Requested
        images:
          items:
            $ref: '#/components/schemas/JobImageRef'
          type: array
          title: Images
        created_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Created At
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
        not_before:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Not Before
          description: 'Queued after a retryable failure: not run before this time (EXEMPLAR_JOB_RETRY_BACKOFF_S)'
        history:
          items:
            $ref: '#/components/schemas/JobAttemptOut'
          type: array
          title: History
          description: Every attempt so far, oldest first (a retried job keeps the attempts before its
            retry)
      type: object
      required:
      - id
      - kind
      - status
      - attempts
      - max_attempts
      - cancel_requested
      title: JobOut
    JobSummary:
      properties:
        id:
          type: string
          title: Id
        kind:
          type: string
          title: Kind
        status:
          type: string
          enum:
          - queued
          - running
          - succeeded
          - failed
          - cancelled
          title: Status
        progress:
          additionalProperties: true
          type: object
          title: Progress
        attempts:
          type: integer
          title: Attempts
        max_attempts:
          type: integer
          title: Max Attempts
        cancel_requested:
          type: boolean
          title: Cancel Requested
        created_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Created At
        started_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Started At
        finished_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Finished At
      type: object
      required:
      - id
      - kind
      - status
      - attempts
      - max_attempts
      - cancel_requested
      title: JobSummary
      description: 'A job in a listing: its state, without payload, result or images (GET the job for
        them).'
    KeyIn:
      properties:
        scope:
          type: string
          enum:
          - read
          - write
          - admin
          title: Scope
          description: 'read: GET; write: read and changes; admin: write and key management'
        name:
          type: string
          maxLength: 100
          title: Name
          description: who or what uses it
          default: ''
      additionalProperties: false
      type: object
      required:
      - scope
      title: KeyIn
    KeyList:
      properties:
        items:
          items:
            $ref: '#/components/schemas/KeyOut'
          type: array
          title: Items
      type: object
      required:
      - items
      title: KeyList
    KeyOut:
      properties:
        id:
          type: string
          title: Id
          description: the key's id (its visible prefix); revoke with it
        name:
          type: string
          title: Name
        scope:
          type: string
          title: Scope
        created_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Created At
        revoked_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Revoked At
      type: object
      required:
      - id
      - name
      - scope
      - created_at
      title: KeyOut
    LLMStatsOut:
      properties:
        model:
          type: string
          title: Model
        endpoint:
          type: string
          title: Endpoint
          description: The configured base URL, or 'embedded' for the built-in model
        started:
          type: boolean
          title: Started
          description: Whether this process has started its LLM client yet
        cache:
          $ref: '#/components/schemas/CacheOut'
        total:
          $ref: '#/components/schemas/RoleUsageOut'
        roles:
          items:
            $ref: '#/components/schemas/RoleUsageOut'
          type: array
          title: Roles
      type: object
      required:
      - model
      - endpoint
      - started
      - cache
      - total
      - roles
      title: LLMStatsOut
    MetricsOut:
      properties:
        relevance:
          type: number
          title: Relevance
        concept:
          type: number
          title: Concept
        complexity:
          type: number
          title: Complexity
        similarity:
          type: number
          title: Similarity
      type: object
      required:
      - relevance
      - concept
      - complexity
      - similarity
      title: MetricsOut
    NewKeyOut:
      properties:
        id:
          type: string
          title: Id
          description: the key's id (its visible prefix); revoke with it
        name:
          type: string
          title: Name
        scope:
          type: string
          title: Scope
        created_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Created At
        revoked_at:
          anyOf:
          - type: string
            format: date-time
          - type: 'null'
          title: Revoked At
        key:
          type: string
          title: Key
          description: 'the key itself: shown this once, only its hash is kept'
      type: object
      required:
      - id
      - name
      - scope
      - created_at
      - key
      title: NewKeyOut
    ParamsOut:
      properties:
        weights:
          additionalProperties:
            type: number
          type: object
          title: Weights
        epsilon:
          type: number
          title: Epsilon
        delta:
          type: number
          title: Delta
        candidates:
          type: integer
          title: Candidates
        max_examples:
          type: integer
          title: Max Examples
        exact_k:
          anyOf:
          - type: integer
          - type: 'null'
          title: Exact K
        token_budget:
          anyOf:
          - type: integer
          - type: 'null'
          title: Token Budget
        mmr_lambda:
          type: number
          title: Mmr Lambda
      type: object
      required:
      - weights
      - epsilon
      - delta
      - candidates
      - max_examples
      - exact_k
      - token_budget
      - mmr_lambda
      title: ParamsOut
    PoolIn:
      properties:
        name:
          type: string
          pattern: ^[A-Za-z0-9][A-Za-z0-9_.\-]{0,99}$
          title: Name
          description: Letters, digits, _ . - (max 100).
        domain:
          type: string
          enum:
          - math
          - tabletop
          - python
          title: Domain
        prompt_format:
          anyOf:
          - type: string
            enum:
            - pot
            - pot_passage
            - cap
          - type: 'null'
          title: Prompt Format
          description: 'Default: pot for math, cap for tabletop.'
        description:
          anyOf:
          - type: string
            maxLength: 10000
          - type: 'null'
          title: Description
        prompt_header:
          anyOf:
          - type: string
            maxLength: 100000
          - type: 'null'
          title: Prompt Header
        selection_params:
          additionalProperties: true
          type: object
          title: Selection Params
        require_approval:
          type: boolean
          title: Require Approval
          description: Augmented examples are selected only once approved (PATCH the example or POST /v1/pools/{name}/review).
          default: false
        answer_check:
          anyOf:
          - type: string
            enum:
            - ans
            - tests
          - type: 'null'
          title: Answer Check
          description: 'python pools: what checks an answer, its expected `ans` (expected_output, the
            default) or its tests (metadata.tests, run after the program). Only for the python domain.'
      additionalProperties: false
      type: object
      required:
      - name
      - domain
      title: PoolIn
    PoolList:
      properties:
        items:
          items:
            $ref: '#/components/schemas/PoolOut'
          type: array
          title: Items
      type: object
      required:
      - items
      title: PoolList
    PoolOut:
      properties:
        name:
          type: string
          title: Name
        domain:
          type: string
          title: Domain
        prompt_format:
          type: string
          title: Prompt Format
        description:
          anyOf:
          - type: string
          - type: 'null'
          title: Description
        prompt_header:
          anyOf:
          - type: string
          - type: 'null'
          title: Prompt Header
        selection_params:
          additionalProperties: true
          type: object
          title: Selection Params
        example_count:
          type: integer
          title: Example Count
        embedding_model:
          anyOf:
          - type: string
          - type: 'null'
          title: Embedding Model
          description: The encoder the pool's vectors were made with (null until its first write); another
            encoder's writes and selections get 409 until a reembed
        embedding_dim:
          anyOf:
          - type: integer
          - type: 'null'
          title: Embedding Dim
        created_at:
          type: string
          format: date-time
          title: Created At
        require_approval:
          type: boolean
          title: Require Approval
          default: false
        answer_check:
          anyOf:
          - type: string
            enum:
            - ans
            - tests
          - type: 'null'
          title: Answer Check
        review_counts:
          additionalProperties:
            type: integer
          type: object
          title: Review Counts
          description: Examples by review state (seed, pending, approved, rejected); states with none
            are left out.
      type: object
      required:
      - name
      - domain
      - prompt_format
      - description
      - prompt_header
      - selection_params
      - example_count
      - created_at
      title: PoolOut
    PoolPatch:
      properties:
        require_approval:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Require Approval
          description: Whether selection waits for augmented examples' approval.
        description:
          anyOf:
          - type: string
            maxLength: 10000
          - type: 'null'
          title: Description
      additionalProperties: false
      type: object
      title: PoolPatch
    ReadyOut:
      properties:
        status:
          type: string
          enum:
          - ready
          - not ready
          title: Status
        checks:
          additionalProperties:
            additionalProperties: true
            type: object
          type: object
          title: Checks
          description: 'Each component: {ok: bool, ...} (database, embedder, llm with the endpoint this
            process calls, sandbox)'
        workers:
          items:
            additionalProperties: true
            type: object
          type: array
          title: Workers
          description: 'Workers seen lately: id, host, pid, kinds, concurrency, llm_endpoint, seen_s_ago'
      type: object
      required:
      - status
      - checks
      title: ReadyOut
    RenderRef:
      properties:
        name:
          type: string
          title: Name
        url:
          anyOf:
          - type: string
          - type: 'null'
          title: Url
          description: GET it for the PNG (set when the solve ran as a job).
      type: object
      required:
      - name
      title: RenderRef
    ReviewChangeOut:
      properties:
        id:
          type: integer
          title: Id
        previous:
          type: string
          enum:
          - seed
          - pending
          - approved
          - rejected
          title: Previous
        state:
          type: string
          enum:
          - seed
          - pending
          - approved
          - rejected
          title: State
      type: object
      required:
      - id
      - previous
      - state
      title: ReviewChangeOut
    ReviewIn:
      properties:
        ids:
          items:
            type: integer
            maximum: 2147483647.0
            minimum: 1.0
          type: array
          minItems: 1
          title: Ids
          description: Example ids of the pool.
        state:
          type: string
          enum:
          - approved
          - rejected
          - pending
          title: State
        reason:
          anyOf:
          - type: string
            maxLength: 2000
          - type: 'null'
          title: Reason
      additionalProperties: false
      type: object
      required:
      - ids
      - state
      title: ReviewIn
      description: 'Approve or reject many examples at once (all or none: an id not in the pool is a 404).'
    ReviewOut:
      properties:
        changed:
          items:
            $ref: '#/components/schemas/ReviewChangeOut'
          type: array
          title: Changed
          description: Examples whose state changed.
        unchanged:
          items:
            type: integer
          type: array
          title: Unchanged
          description: Ids already in that state (or seeds, which keep theirs when asked for pending).
      type: object
      required:
      - changed
      - unchanged
      title: ReviewOut
    RoleUsageOut:
      properties:
        role:
          type: string
          title: Role
          description: The call's role, e.g. code_generation, concept_extraction; '*' for the total
        calls:
          type: integer
          title: Calls
        cache_hits:
          type: integer
          title: Cache Hits
        cache_misses:
          type: integer
          title: Cache Misses
        errors:
          type: integer
          title: Errors
        prompt_tokens:
          type: integer
          title: Prompt Tokens
          description: Tokens the endpoint processed (cache hits count 0)
        completion_tokens:
          type: integer
          title: Completion Tokens
        latency_ms:
          type: number
          title: Latency Ms
          description: Sum of call latencies
      type: object
      required:
      - role
      - calls
      - cache_hits
      - cache_misses
      - errors
      - prompt_tokens
      - completion_tokens
      - latency_ms
      title: RoleUsageOut
    SelectBatchIn:
      properties:
        max_examples:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Max Examples
          description: Upper bound on |C|.
        exact_k:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Exact K
          description: 'Return exactly k examples: no epsilon stop (pruning still applies).'
        weights:
          anyOf:
          - $ref: '#/components/schemas/Weights'
          - type: 'null'
          description: Metric weights w.
        epsilon:
          anyOf:
          - type: number
            maximum: 100.0
            minimum: 0.0
          - type: 'null'
          title: Epsilon
          description: Convergence threshold.
        delta:
          anyOf:
          - type: number
            maximum: 2.0
            minimum: 0.0
          - type: 'null'
          title: Delta
          description: Acceptable redundancy difference.
        candidates:
          anyOf:
          - type: integer
            maximum: 10000.0
            minimum: 1.0
          - type: 'null'
          title: Candidates
          description: 'K: size of the candidate set C'' (top-K by relevance).'
        token_budget:
          anyOf:
          - type: integer
            maximum: 10000000.0
            minimum: 0.0
          - type: 'null'
          title: Token Budget
          description: Upper bound on the rendered prompt's tokens (approximate count).
        mmr_lambda:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Mmr Lambda
          description: Relevance/diversity trade-off for mmr.
        order:
          anyOf:
          - type: string
            enum:
            - best_last
            - best_first
            - pool
          - type: 'null'
          title: Order
          description: 'Prompt order: best_last puts the best example right before the question; pool
            keeps the chosen examples in pool order, so questions that share examples share the prompt''s
            opening (a server''s prefix cache reuses it); fixed and all keep pool order.'
        pool:
          type: string
          maxLength: 100
          minLength: 1
          title: Pool
          description: Name of the pool to select from.
        questions:
          items:
            $ref: '#/components/schemas/BatchQuestion'
          type: array
          maxItems: 256
          minItems: 1
          title: Questions
          description: The test questions (at most 256); each gets the selection /v1/select would give
            it, in this order.
        strategy:
          type: string
          enum:
          - scheme1
          - top_k
          - mmr
          - fixed
          - all
          - auto
          title: Strategy
          description: As in /v1/select, for every question.
          default: scheme1
      additionalProperties: false
      type: object
      required:
      - pool
      - questions
      title: SelectBatchIn
    SelectBatchOut:
      properties:
        pool:
          type: string
          title: Pool
        strategy:
          type: string
          title: Strategy
        results:
          items:
            $ref: '#/components/schemas/SelectOut'
          type: array
          title: Results
          description: One per question, in the request's order.
        embedding_calls:
          type: integer
          title: Embedding Calls
          description: 'Encoder calls this request made: 1, or 0 when every question''s features were
            cached.'
        llm_calls:
          type: integer
          title: Llm Calls
          description: LLM calls for the questions' features, all questions.
        timings_ms:
          additionalProperties:
            type: number
          type: object
          title: Timings Ms
          description: features (LLM texts and the one encoder call), select (every question's selection),
            total
      type: object
      required:
      - pool
      - strategy
      - results
      - embedding_calls
      - llm_calls
      - timings_ms
      title: SelectBatchOut
    SelectIn:
      properties:
        max_examples:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Max Examples
          description: Upper bound on |C|.
        exact_k:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Exact K
          description: 'Return exactly k examples: no epsilon stop (pruning still applies).'
        weights:
          anyOf:
          - $ref: '#/components/schemas/Weights'
          - type: 'null'
          description: Metric weights w.
        epsilon:
          anyOf:
          - type: number
            maximum: 100.0
            minimum: 0.0
          - type: 'null'
          title: Epsilon
          description: Convergence threshold.
        delta:
          anyOf:
          - type: number
            maximum: 2.0
            minimum: 0.0
          - type: 'null'
          title: Delta
          description: Acceptable redundancy difference.
        candidates:
          anyOf:
          - type: integer
            maximum: 10000.0
            minimum: 1.0
          - type: 'null'
          title: Candidates
          description: 'K: size of the candidate set C'' (top-K by relevance).'
        token_budget:
          anyOf:
          - type: integer
            maximum: 10000000.0
            minimum: 0.0
          - type: 'null'
          title: Token Budget
          description: Upper bound on the rendered prompt's tokens (approximate count).
        mmr_lambda:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Mmr Lambda
          description: Relevance/diversity trade-off for mmr.
        order:
          anyOf:
          - type: string
            enum:
            - best_last
            - best_first
            - pool
          - type: 'null'
          title: Order
          description: 'Prompt order: best_last puts the best example right before the question; pool
            keeps the chosen examples in pool order, so questions that share examples share the prompt''s
            opening (a server''s prefix cache reuses it); fixed and all keep pool order.'
        pool:
          type: string
          maxLength: 100
          minLength: 1
          title: Pool
          description: Name of the pool to select from.
        question:
          type: string
          maxLength: 100000
          minLength: 1
          title: Question
          description: The test question.
        passage:
          anyOf:
          - type: string
            maxLength: 100000
          - type: 'null'
          title: Passage
          description: Context of the question (SVAMP passage, CaP `objects = [...]`).
        strategy:
          anyOf:
          - type: string
            enum:
            - scheme1
            - top_k
            - mmr
            - fixed
            - all
            - auto
          - type: 'null'
          title: Strategy
          description: 'scheme1 (the paper), top_k, mmr, fixed (the pool''s seed examples in pool order:
            PoT''s fixed prompt), all (every example of the pool) or auto (the strategy and knobs the
            pool''s accuracy calibration chose; fixed on a pool never calibrated). Default: auto on a
            calibrated pool, else scheme1.'
      additionalProperties: false
      type: object
      required:
      - pool
      - question
      title: SelectIn
    SelectKnobs:
      properties:
        max_examples:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Max Examples
          description: Upper bound on |C|.
        exact_k:
          anyOf:
          - type: integer
            maximum: 1000.0
            minimum: 1.0
          - type: 'null'
          title: Exact K
          description: 'Return exactly k examples: no epsilon stop (pruning still applies).'
        weights:
          anyOf:
          - $ref: '#/components/schemas/Weights'
          - type: 'null'
          description: Metric weights w.
        epsilon:
          anyOf:
          - type: number
            maximum: 100.0
            minimum: 0.0
          - type: 'null'
          title: Epsilon
          description: Convergence threshold.
        delta:
          anyOf:
          - type: number
            maximum: 2.0
            minimum: 0.0
          - type: 'null'
          title: Delta
          description: Acceptable redundancy difference.
        candidates:
          anyOf:
          - type: integer
            maximum: 10000.0
            minimum: 1.0
          - type: 'null'
          title: Candidates
          description: 'K: size of the candidate set C'' (top-K by relevance).'
        token_budget:
          anyOf:
          - type: integer
            maximum: 10000000.0
            minimum: 0.0
          - type: 'null'
          title: Token Budget
          description: Upper bound on the rendered prompt's tokens (approximate count).
        mmr_lambda:
          anyOf:
          - type: number
            maximum: 1.0
            minimum: 0.0
          - type: 'null'
          title: Mmr Lambda
          description: Relevance/diversity trade-off for mmr.
        order:
          anyOf:
          - type: string
            enum:
            - best_last
            - best_first
            - pool
          - type: 'null'
          title: Order
          description: 'Prompt order: best_last puts the best example right before the question; pool
            keeps the chosen examples in pool order, so questions that share examples share the prompt''s
            opening (a server''s prefix cache reuses it); fixed and all keep pool order.'
      additionalProperties: false
      type: object
      title: SelectKnobs
      description: 'The knobs of a selection, any left out keep the pool''s (or the service''s) value;
        the

        body of /v1/select adds the pool, question and strategy, /v1/solve takes them as `select`.'
    SelectOut:
      properties:
        pool:
          type: string
          title: Pool
        strategy:
          type: string
          title: Strategy
          description: The strategy asked for (auto when the default was auto).
        strategy_used:
          type: string
          title: Strategy Used
          description: The strategy that selected the examples (auto's calibrated choice, else the one
            asked for).
          default: ''
        why:
          anyOf:
          - type: string
          - type: 'null'
          title: Why
          description: 'auto: why this strategy (the calibration''s paired evidence, or that the pool
            was never calibrated).'
        examples:
          items:
            $ref: '#/components/schemas/ChosenOut'
          type: array
          title: Examples
          description: Chosen examples in prompt order.
        prompt:
          type: string
          title: Prompt
          description: The few-shot prompt in the pool's format, ending with the open question.
        prompt_tokens:
          type: integer
          title: Prompt Tokens
        params:
          $ref: '#/components/schemas/ParamsOut'
          description: The parameters in effect (defaults <- pool <- request).
        trace:
          items:
            $ref: '#/components/schemas/TraceStepOut'
          type: array
          title: Trace
        stop_reason:
          type: string
          title: Stop Reason
        candidates:
          type: integer
          title: Candidates
        llm_calls:
          type: integer
          title: Llm Calls
          description: LLM calls this request made (0 when the features were cached).
        concepts:
          anyOf:
          - type: string
          - type: 'null'
          title: Concepts
          description: The question's LLM concept list.
        rough_answer:
          anyOf:
          - type: string
          - type: 'null'
          title: Rough Answer
          description: The LLM's zero-shot rough answer.
        llm_errors:
          items:
            type: string
          type: array
          title: Llm Errors
        timings_ms:
          additionalProperties:
            type: number
          type: object
          title: Timings Ms
        feature_cached_calls:
          type: integer
          title: Feature Cached Calls
          description: Feature calls the LLM cache answered (0 when this process had the question's features
            already).
          default: 0
        feature_prompt_tokens:
          type: integer
          title: Feature Prompt Tokens
          description: Prompt tokens of the feature calls.
          default: 0
        feature_completion_tokens:
          type: integer
          title: Feature Completion Tokens
          description: Completion tokens of the feature calls.
          default: 0
        domain:
          type: string
          title: Domain
          description: The pool's domain.
          default: math
        prompt_format:
          type: string
          title: Prompt Format
          description: The pool's prompt format.
          default: pot
      type: object
      required:
      - pool
      - strategy
      - examples
      - prompt
      - prompt_tokens
      - params
      - trace
      - stop_reason
      - candidates
      - llm_calls
      - concepts
      - rough_answer
      - llm_errors
      - timings_ms
      title: SelectOut
    SelectionSummary:
      properties:
        stop_reason:
          type: string
          title: Stop Reason
        candidates:
          type: integer
          title: Candidates
        concepts:
          anyOf:
          - type: string
          - type: 'null'
          title: Concepts
        rough_answer:
          anyOf:
          - type: string
          - type: 'null'
          title: Rough Answer
        llm_errors:
          items:
            type: string
          type: array
          title: Llm Errors
        timings_ms:
          additionalProperties:
            type: number
          type: object
          title: Timings Ms
      type: object
      required:
      - stop_reason
      - candidates
      - concepts
      - rough_answer
      - llm_errors
      - timings_ms
      title: SelectionSummary
    SolveIn:
      properties:
        pool:
          type: string
          maxLength: 100
          minLength: 1
          title: Pool
          description: Name of the pool whose examples prompt the LLM.
        question:
          anyOf:
          - type: string
            maxLength: 100000
          - type: 'null'
          title: Question
          description: 'The question (math), or the instruction for a tabletop scene (a whole CaP query
            `objects = [...]\n# ...` is taken as it is). With a task, leave it out: the task''s query
            is used.'
        passage:
          anyOf:
          - type: string
            maxLength: 100000
          - type: 'null'
          title: Passage
          description: Context of the question (SVAMP).
        task:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Task
          description: 'Tabletop: a task {template, attributes?, seed?}; its scene is sampled, its query
            `objects = [...]\n# <instruction>.` is the question and its check decides success.'
        scene:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Scene
          description: 'Tabletop: an explicit scene {"objects": [...], "seed"?} (no check).'
        strategy:
          anyOf:
          - type: string
            enum:
            - scheme1
            - top_k
            - mmr
            - fixed
            - all
            - auto
          - type: 'null'
          title: Strategy
          description: 'scheme1 (the paper), top_k, mmr, fixed (the pool''s seed examples in pool order:
            PoT''s fixed prompt), all (every example of the pool) or auto (the strategy and knobs the
            pool''s accuracy calibration chose; fixed on a pool never calibrated). Default: auto on a
            calibrated pool, else scheme1.'
        select:
          anyOf:
          - $ref: '#/components/schemas/SelectKnobs'
          - type: 'null'
          description: The /v1/select knobs (weights, epsilon, ...).
        retries:
          type: integer
          maximum: 3.0
          minimum: 0.0
          title: Retries
          description: 'Tries after the first: a program that crashes, times out, sets no `ans` or (with
            a task) fails its check goes back to the LLM with its error.'
          default: 0
        samples:
          type: integer
          maximum: 10.0
          minimum: 1.0
          title: Samples
          description: 'Self-consistency (PoT): programs sampled at `temperature`, each with its own `retries`;
            the answer is the majority over the samples whose program ran (ties: the answer that came
            first). 1: one greedy program.'
          default: 1
        temperature:
          anyOf:
          - type: number
            maximum: 2.0
            minimum: 0.0
          - type: 'null'
          title: Temperature
          description: Sampling temperature; default 0 for one sample, 0.4 (PoT's) for several.
        seed:
          type: integer
          maximum: 2147483647.0
          minimum: 0.0
          title: Seed
          description: 'Samples: sample i is drawn with seed + i (and cached under it), so the same request
            gives the same samples; change it for fresh ones.'
          default: 0
        max_tokens:
          anyOf:
          - type: integer
            maximum: 4096.0
            minimum: 1.0
          - type: 'null'
          title: Max Tokens
          description: 'Completion limit per try (default: the pool format''s).'
        expected:
          anyOf:
          - type: number
          - type: boolean
          - type: string
          - items: {}
            type: array
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Expected
          description: 'Math: the gold answer; the response then has `correct` (never retried on). Python
            pools: the expected `ans`, any JSON value (compared as a whole).'
        use_abs:
          type: boolean
          title: Use Abs
          description: 'Math: compare abs(ans), as PoT does for SVAMP.'
          default: false
        timeout_s:
          anyOf:
          - type: number
            maximum: 600.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Timeout S
          description: 'Per program run (default: the sandbox''s / the tabletop''s).'
      additionalProperties: false
      type: object
      required:
      - pool
      title: SolveIn
      description: 'One question to a checked answer: select, prompt, generate, run, retry on failure.'
    SolveOut:
      properties:
        pool:
          type: string
          title: Pool
        domain:
          type: string
          title: Domain
        strategy:
          type: string
          title: Strategy
          description: The strategy asked for (auto when the default was auto).
        strategy_used:
          type: string
          title: Strategy Used
          description: The strategy that selected the examples.
          default: ''
        why:
          anyOf:
          - type: string
          - type: 'null'
          title: Why
          description: 'auto: why this strategy.'
        model:
          type: string
          title: Model
          description: The LLM that wrote the code.
        question:
          type: string
          title: Question
          description: 'The question as the prompt ends with it (tabletop: the CaP query).'
        passage:
          anyOf:
          - type: string
          - type: 'null'
          title: Passage
        ok:
          type: boolean
          title: Ok
          description: The last try's program ran to an answer (math) or without error and, with a task,
            passed its check.
        ans:
          title: Ans
          description: 'Math: the last try''s `ans`.'
        correct:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Correct
          description: 'Math, with `expected`: the last try''s answer is right.'
        success:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Success
          description: 'Tabletop: the last try''s verdict (null without a task).'
        error:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Error
          description: The last try's error.
        code:
          type: string
          title: Code
          description: The last try's program.
        renders:
          items:
            $ref: '#/components/schemas/RenderRef'
          type: array
          title: Renders
          description: 'Tabletop: the last try''s images.'
        tries:
          items:
            $ref: '#/components/schemas/TryOut'
          type: array
          title: Tries
        examples:
          items:
            $ref: '#/components/schemas/ExampleUsed'
          type: array
          title: Examples
          description: The examples in the prompt, in prompt order.
        prompt:
          type: string
          title: Prompt
          description: The few-shot prompt of the first try.
        prompt_tokens:
          type: integer
          title: Prompt Tokens
          description: The first try's prompt as the LLM counted it.
        selection:
          $ref: '#/components/schemas/SelectionSummary'
        steps:
          items:
            $ref: '#/components/schemas/StepOut'
          type: array
          title: Steps
          description: features, then per try generation (or retry) and execution.
        totals:
          $ref: '#/components/schemas/Totals'
        vote:
          anyOf:
          - $ref: '#/components/schemas/VoteOut'
          - type: 'null'
          description: 'With samples > 1: the vote; the top-level answer fields are then the winning sample''s
            last try.'
        job_id:
          anyOf:
          - type: string
          - type: 'null'
          title: Job Id
          description: Set when the solve ran as a job.
      type: object
      required:
      - pool
      - domain
      - strategy
      - model
      - question
      - ok
      - code
      - tries
      - examples
      - prompt
      - prompt_tokens
      - selection
      - steps
      - totals
      title: SolveOut
    StepOut:
      properties:
        step:
          type: string
          enum:
          - features
          - generation
          - retry
          - execution
          title: Step
        attempt:
          type: integer
          title: Attempt
          description: The try the step belongs to (0 for features).
        sample:
          type: integer
          title: Sample
          description: The sample the step belongs to (1-based).
          default: 1
        llm_calls:
          type: integer
          title: Llm Calls
          description: Calls that reached the LLM (not the cache).
        cached_calls:
          type: integer
          title: Cached Calls
          description: Calls answered from the LLM cache.
        prompt_tokens:
          type: integer
          title: Prompt Tokens
        completion_tokens:
          type: integer
          title: Completion Tokens
        seconds:
          type: number
          title: Seconds
          description: Wall time of the step.
      type: object
      required:
      - step
      - attempt
      - llm_calls
      - cached_calls
      - prompt_tokens
      - completion_tokens
      - seconds
      title: StepOut
      description: One step's cost, from the LLM layer's accounting (server-counted tokens).
    TabletopExecuteIn:
      properties:
        kind:
          type: string
          const: tabletop
          title: Kind
          default: tabletop
        code:
          type: string
          minLength: 1
          title: Code
          description: The robot program (CaP-style Python)
        scene:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Scene
          description: 'An explicit scene: objects and, optionally, their poses/seed'
        task:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Task
          description: 'A task {template, attributes, seed}: its scene is sampled and its success check
            decides `success`'
        timeout_s:
          anyOf:
          - type: number
            maximum: 600.0
            exclusiveMinimum: 0.0
          - type: 'null'
          title: Timeout S
          description: Per program
        max_actions:
          anyOf:
          - type: integer
            maximum: 10000.0
            minimum: 1.0
          - type: 'null'
          title: Max Actions
      additionalProperties: false
      type: object
      required:
      - code
      title: TabletopExecuteIn
      description: '`POST /v1/execute` with kind "tabletop": run a robot program in the simulator, as
        a job.'
    Totals:
      properties:
        llm_calls:
          type: integer
          title: Llm Calls
        cached_calls:
          type: integer
          title: Cached Calls
        prompt_tokens:
          type: integer
          title: Prompt Tokens
        completion_tokens:
          type: integer
          title: Completion Tokens
        seconds:
          type: number
          title: Seconds
      type: object
      required:
      - llm_calls
      - cached_calls
      - prompt_tokens
      - completion_tokens
      - seconds
      title: Totals
    TraceStepOut:
      properties:
        iteration:
          type: integer
          title: Iteration
        chosen:
          anyOf:
          - type: integer
          - type: 'null'
          title: Chosen
          description: Example id moved into C this iteration.
        score:
          anyOf:
          - type: number
          - type: 'null'
          title: Score
        pruned:
          anyOf:
          - type: integer
          - type: 'null'
          title: Pruned
          description: Example id removed from C as redundant.
        redundancy:
          anyOf:
          - items:
              type: number
            type: array
          - type: 'null'
          title: Redundancy
          description: '[R0, R1] when computed.'
        skipped_over_budget:
          items:
            type: integer
          type: array
          title: Skipped Over Budget
        stop:
          anyOf:
          - type: string
          - type: 'null'
          title: Stop
      type: object
      required:
      - iteration
      - chosen
      - score
      - pruned
      - redundancy
      - skipped_over_budget
      - stop
      title: TraceStepOut
    TryOut:
      properties:
        attempt:
          type: integer
          title: Attempt
          description: 1 for the first try (of its sample).
        sample:
          type: integer
          title: Sample
          description: The sample this try belongs to (1-based).
          default: 1
        code:
          type: string
          title: Code
          description: The program the LLM wrote.
        prompt_added:
          anyOf:
          - type: string
          - type: 'null'
          title: Prompt Added
          description: 'Retries: what the follow-up added after `prompt` (each failed program, its `#
            Error: ...` line and a fresh start of the answer).'
        prompt_tokens:
          type: integer
          title: Prompt Tokens
        completion_tokens:
          type: integer
          title: Completion Tokens
        cached:
          type: boolean
          title: Cached
          description: The completion came from the LLM cache.
        finish_reason:
          anyOf:
          - type: string
          - type: 'null'
          title: Finish Reason
        failure:
          anyOf:
          - type: string
          - type: 'null'
          title: Failure
          description: 'Why this try is not an answer (null: it is).'
        ans:
          title: Ans
          description: 'Math: `ans` as PoT normalises it.'
        stdout:
          type: string
          title: Stdout
          default: ''
        error:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Error
          description: 'The program''s error: type, message, line.'
        correct:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Correct
          description: Math, with `expected`.
        success:
          anyOf:
          - type: boolean
          - type: 'null'
          title: Success
          description: 'Tabletop: the task''s check (null without a task).'
        episode:
          anyOf:
          - additionalProperties: true
            type: object
          - type: 'null'
          title: Episode
          description: 'Tabletop: the episode (actions, final_poses, child_calls, duration_ms, ...).'
        renders:
          items:
            $ref: '#/components/schemas/RenderRef'
          type: array
          title: Renders
      type: object
      required:
      - attempt
      - code
      - prompt_tokens
      - completion_tokens
      - cached
      - failure
      title: TryOut
    VoteGroup:
      properties:
        ans:
          title: Ans
          description: The answer (as its first sample gave it).
        samples:
          items:
            type: integer
          type: array
          title: Samples
          description: The samples that gave it (1-based).
      type: object
      required:
      - ans
      - samples
      title: VoteGroup
    VoteOut:
      properties:
        samples:
          type: integer
          title: Samples
          description: Samples drawn.
        voted:
          type: integer
          title: Voted
          description: Samples whose last try ran to an answer (the others have no vote).
        chosen_sample:
          anyOf:
          - type: integer
          - type: 'null'
          title: Chosen Sample
          description: 'The sample whose answer won (its first; null: no sample had an answer, the last
            sample is reported).'
        temperature:
          type: number
          title: Temperature
        groups:
          items:
            $ref: '#/components/schemas/VoteGroup'
          type: array
          title: Groups
          description: 'Answers by votes, most first; ties: first seen first.'
      type: object
      required:
      - samples
      - voted
      - chosen_sample
      - temperature
      - groups
      title: VoteOut
      description: 'PoT''s self-consistency: the samples whose program ran vote with their answer.'
    Weights:
      properties:
        relevance:
          anyOf:
          - type: number
          - type: 'null'
          title: Relevance
        concept:
          anyOf:
          - type: number
          - type: 'null'
          title: Concept
        complexity:
          anyOf:
          - type: number
          - type: 'null'
          title: Complexity
        similarity:
          anyOf:
          - type: number
          - type: 'null'
          title: Similarity
      additionalProperties: false
      type: object
      title: Weights
      description: Weights of the four metrics; any left out keep the pool's (or the default) value.
  securitySchemes:
    bearer:
      type: http
      description: '`Authorization: Bearer <key>`; create one with `exemplar keys create --scope read|write|admin`'
      scheme: bearer
    apiKey:
      type: apiKey
      description: the same key in an `X-API-Key` header
      in: header
      name: X-API-Key
