openapi: 3.1.0
info:
  title: semmap HTTP API
  version: 0.1.0
  summary: Semantic maps of urban scenes for mobile robots.
  description: |
    semmapd serves a persistent, georeferenced semantic map (Posner, Schroeter & Newman,
    RAS 2008 labels fused into OctoMap tiles) and keeps mapping while it serves.

    * Positions are given either in the map's ENU frame (`x`, `y`[, `z`]: east, north, up
      metres from the map origin, see `GET /v1/map`) or in WGS84 (`lat`, `lon`[, `alt`]:
      degrees, ellipsoidal metres) — never both. Without `z` / `alt` the query is at the
      origin's height (z = 0).
    * Unknown parameters are errors (a typo never silently falls back to a default).
    * Every client error is a 4xx with an `Error` body naming the parameter at fault; 5xx
      bodies never carry internals.
    * Reads are open unless the server is configured with closed reads (then send
      `Authorization: Bearer <read or write token>`); uploads always need the write token.
    * `OPTIONS` on any path answers 204 with `Allow`; origins listed in the server's
      `http.cors_origins` also get CORS headers (docs/api.md, "Security").
    * Deployment, limits and the reverse-proxy set-up are in docs/api.md.
  license:
    name: see repository
servers:
  - url: http://127.0.0.1:8080
    description: default loopback binding
security:
  - {}
  - bearer: []
tags:
  - name: map
  - name: queries
  - name: ingest
  - name: operations

paths:
  /v1/health:
    get:
      tags: [operations]
      summary: Liveness (always open, even when reads are closed).
      operationId: health
      security: [{}]
      responses:
        '200':
          description: The server is up.
          content:
            application/json:
              schema:
                type: object
                required: [status, problems, version, ingest, queue_depth]
                properties:
                  status:
                    enum: [ok, degraded]
                    description: degraded while recent frames failed to fuse into the map or the pipeline falls behind
                  problems: {type: array, items: {type: string}, description: one sentence per problem; empty when ok}
                  version: {type: string}
                  ingest: {enum: [enabled, disabled], description: disabled when started without a model}
                  queue_depth: {type: integer, minimum: 0}
                  pipeline:
                    type: object
                    description: present with ingest enabled
                    properties:
                      recent_frames: {type: integer, minimum: 0, description: attempts to fuse among the last 32}
                      recent_failures: {type: integer, minimum: 0}
                      arriving_per_s: {type: number, description: frames offered per second, last 10 s}
                      done_per_s: {type: number, description: frames fused (or already in the map) per second, last 10 s}
                      behind: {type: boolean, description: done_per_s below 90 % of arriving_per_s over a full 10 s}
        '400': {$ref: '#/components/responses/BadRequest'}

  /v1/map:
    get:
      tags: [map]
      summary: The map's origin, resolution, bounds, classes, voxel counts and runs.
      operationId: mapInfo
      responses:
        '200':
          description: Map summary.
          content:
            application/json:
              schema: {$ref: '#/components/schemas/MapInfo'}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/classes:
    get:
      tags: [map]
      summary: The class taxonomy (tree of classes with colours, and the meta classes).
      operationId: classes
      responses:
        '200':
          description: Classes.
          content:
            application/json:
              schema:
                type: object
                required: [classes, meta_classes]
                properties:
                  classes:
                    type: array
                    items: {$ref: '#/components/schemas/ClassInfo'}
                  meta_classes:
                    type: array
                    items:
                      type: object
                      required: [name, display_name, members]
                      properties:
                        name: {type: string, examples: [tarmac_paved]}
                        display_name: {type: string}
                        members: {type: array, items: {type: string}}
        '401': {$ref: '#/components/responses/Unauthorized'}

  /v1/nearest:
    get:
      tags: [queries]
      summary: The k labelled voxels of a class nearest to a position.
      description: |
        `class` may be a leaf (`pavement`) or an inner node (`wall` = any wall material).
        Distances are 3-D Euclidean from the query position to voxel centres.
      operationId: nearest
      parameters:
        - {$ref: '#/components/parameters/Class'}
        - {$ref: '#/components/parameters/X'}
        - {$ref: '#/components/parameters/Y'}
        - {$ref: '#/components/parameters/Z'}
        - {$ref: '#/components/parameters/Lat'}
        - {$ref: '#/components/parameters/Lon'}
        - {$ref: '#/components/parameters/Alt'}
        - name: k
          in: query
          description: Number of results (configurable maximum, default 1000).
          schema: {type: integer, minimum: 1, maximum: 1000, default: 1}
        - name: max_distance_m
          in: query
          description: Search radius [m] (configurable maximum, default 1000).
          schema: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 50}
        - {$ref: '#/components/parameters/MinConfidence'}
        - name: min_patch_m2
          in: query
          description: |
            A place to go to, not a stray voxel: only voxels whose patch (the 26-connected voxels of
            the class around it) covers at least this surface [m²]. 0 = any voxel. Planners should
            ask 1 (docs/map.md: far more answers right); a query with it costs ~34× one without.
          schema: {type: number, minimum: 0, maximum: 100, default: 0}
      responses:
        '200':
          description: Nearest voxels, closest first (empty when none within max_distance_m).
          content:
            application/json:
              schema:
                type: object
                required: [query, results]
                properties:
                  query:
                    type: object
                    properties:
                      class: {type: string}
                      enu: {$ref: '#/components/schemas/Vec3'}
                      k: {type: integer}
                      max_distance_m: {type: number}
                      min_confidence: {type: number}
                      min_patch_m2: {type: number}
                  results:
                    type: array
                    items: {$ref: '#/components/schemas/VoxelHit'}
              example:
                query: {class: pavement, enu: [0, 0, 0], k: 1, max_distance_m: 50, min_confidence: 0}
                results:
                  - {class: pavement, enu: [2.05, 1.05, 0.05], wgs84: [51.7519695, -1.2577205, 110.05],
                     distance_m: 2.35, confidence: 0.9, observations: 4}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/voxels:
    get:
      tags: [queries]
      summary: Labelled voxels inside a box, paged.
      operationId: voxels
      parameters:
        - {$ref: '#/components/parameters/Bbox'}
        - {$ref: '#/components/parameters/BboxWgs84'}
        - name: class
          in: query
          description: Only voxels of this class (leaf or inner node).
          schema: {type: string}
        - {$ref: '#/components/parameters/MinConfidence'}
        - name: limit
          in: query
          description: Page size (configurable maximum, default 10000).
          schema: {type: integer, minimum: 1, maximum: 10000, default: 1000}
        - name: offset
          in: query
          description: Index of the first voxel of the page (use `next_offset` of the previous page).
          schema: {type: integer, minimum: 0, default: 0}
      responses:
        '200':
          description: One page of voxels.
          content:
            application/json:
              schema:
                type: object
                required: [voxels, count, offset, next_offset, bbox_enu]
                properties:
                  voxels: {type: array, items: {$ref: '#/components/schemas/VoxelHit'}}
                  count: {type: integer}
                  offset: {type: integer}
                  next_offset: {type: [integer, 'null'], description: null on the last page}
                  bbox_enu:
                    type: array
                    items: {$ref: '#/components/schemas/Vec3'}
                    minItems: 2
                    maxItems: 2
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/describe:
    get:
      tags: [queries]
      summary: A composite description of a place ("Pavement and Brick wall and Vehicle").
      operationId: describe
      parameters:
        - {$ref: '#/components/parameters/X'}
        - {$ref: '#/components/parameters/Y'}
        - {$ref: '#/components/parameters/Z'}
        - {$ref: '#/components/parameters/Lat'}
        - {$ref: '#/components/parameters/Lon'}
        - {$ref: '#/components/parameters/Alt'}
        - name: radius_m
          in: query
          description: Radius of the place [m] (configurable maximum, default 100).
          schema: {type: number, exclusiveMinimum: 0, maximum: 100, default: 5}
        - name: min_fraction
          in: query
          description: Name the classes covering at least this share of the place's voxels.
          schema: {type: number, minimum: 0, maximum: 1, default: 0.1}
      responses:
        '200':
          description: The classes within the radius, most frequent first.
          content:
            application/json:
              schema:
                type: object
                required: [description, classes, voxels]
                properties:
                  description: {type: string, examples: ['Pavement and Brick wall and Vehicle']}
                  classes:
                    type: array
                    items:
                      type: object
                      properties:
                        class: {type: string}
                        display_name: {type: string}
                        fraction: {type: number, minimum: 0, maximum: 1}
                  voxels: {type: integer}
                  query:
                    type: object
                    properties:
                      enu: {$ref: '#/components/schemas/Vec3'}
                      radius_m: {type: number}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/costmap:
    get:
      tags: [queries]
      summary: A 2-D cost raster of a box for planners (JSON, or ROS map_server PGM / YAML / PNG).
      description: |
        Each cell takes the cost of the labelled voxels in its column (0 free .. 254 lethal);
        cells without voxels get `unknown_cost` (255 = ROS "unknown"), labelled voxels of
        classes not listed in `costs` get `unlisted_cost`. `pgm` and `yaml` are exactly the
        files `semmap export --format costmap` writes: map_server trinary mode, pixel =
        255 − cost, unknown = 205, the image's first row is the north edge, and the YAML's
        `origin` is the south-west corner. `png` carries the same pixels as the PGM. In JSON,
        `cells` are the raw costs with row 0 at the south edge.
      operationId: costmap
      parameters:
        - {$ref: '#/components/parameters/Bbox'}
        - {$ref: '#/components/parameters/BboxWgs84'}
        - name: costs
          in: query
          required: true
          description: |
            `class:cost` pairs, comma separated, cost 0..254. An inner node sets all its
            leaves; a leaf named explicitly keeps its own cost.
          schema: {type: string, examples: ['pavement:0,tarmac:254,grass:60,wall:254']}
        - name: resolution_m
          in: query
          schema: {type: number, minimum: 0.05, maximum: 100, default: 0.5}
        - name: unknown_cost
          in: query
          schema: {type: integer, minimum: 0, maximum: 255, default: 255}
        - name: unlisted_cost
          in: query
          schema: {type: integer, minimum: 0, maximum: 254, default: 254}
        - name: format
          in: query
          schema: {enum: [json, png, pgm, yaml], default: json}
      responses:
        '200':
          description: The raster.
          content:
            application/json:
              schema:
                type: object
                required: [width, height, resolution_m, origin_enu, row_order, cells]
                properties:
                  width: {type: integer}
                  height: {type: integer}
                  resolution_m: {type: number}
                  origin_enu: {type: array, items: {type: number}, minItems: 2, maxItems: 2, description: south-west corner}
                  row_order: {const: south_to_north}
                  unknown: {const: 255}
                  cells: {type: array, items: {type: integer, minimum: 0, maximum: 255}}
            image/png: {schema: {type: string, contentMediaType: image/png}}
            image/x-portable-graymap: {schema: {type: string}}
            application/yaml: {schema: {type: string}}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/export:
    get:
      tags: [map]
      summary: The map (or a box of it) as a file other tools open.
      description: |
        The same bytes `semmap export` writes: `ply` / `pcd` labelled voxel centres (binary,
        or ASCII with `ascii=1`), `ot` a SemanticOcTree, `color-ot` a stock ColorOcTree for
        octovis, `geojson` one MultiPolygon per class in WGS84. One export runs at a time (503
        with Retry-After while another does); responses are capped (configurable, default
        256 MB): export a `bbox` when the whole map is larger. If `X-Export-Offset-Enu` is
        present, file coordinates are ENU minus that offset.
      operationId: exportMap
      parameters:
        - name: format
          in: query
          required: true
          schema: {enum: [ply, pcd, geojson, ot, color-ot]}
        - {$ref: '#/components/parameters/Bbox'}
        - {$ref: '#/components/parameters/BboxWgs84'}
        - {$ref: '#/components/parameters/MinConfidence'}
        - name: ascii
          in: query
          schema: {type: integer, enum: [0, 1], default: 0}
        - name: geojson_cell_m
          in: query
          schema: {type: number, minimum: 0.05, maximum: 100, default: 0.5}
      responses:
        '200':
          description: The file (Content-Disposition names it).
          headers:
            X-Export-Voxels: {schema: {type: integer}}
            X-Export-Offset-Enu: {schema: {type: string}, description: 'x,y,z metres'}
          content:
            application/octet-stream: {schema: {type: string}}
            application/geo+json: {schema: {type: object}}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '503': {$ref: '#/components/responses/Unavailable'}
        '500': {$ref: '#/components/responses/ServerError'}

  /v1/frames:
    post:
      tags: [ingest]
      summary: Push one frame (image, scan, calibration, pose) to be labelled and fused.
      description: |
        Needs `Authorization: Bearer <write token>` (checked before the body is read).
        The frame joins the bounded labelling queue; when the queue is full the answer is 503
        with `Retry-After` and nothing is stored. A 202 frame is committed to the map before
        a clean shutdown completes; poll `GET /v1/frames/{id}` until `fused`.
        Bodies: `Content-Length` required (no chunked or compressed bodies), at most
        `http.max_body_mb` (default 64 MB).
      operationId: postFrame
      security:
        - bearer: []
      requestBody:
        required: true
        content:
          application/json:
            schema: {$ref: '#/components/schemas/FrameUpload'}
          multipart/form-data:
            schema:
              type: object
              required: [meta, scan]
              properties:
                meta:
                  description: FrameUpload without the `data` fields.
                  type: string
                  contentMediaType: application/json
                image: {type: string, contentMediaType: application/octet-stream, description: PNG or JPEG bytes}
                scan: {type: string, contentMediaType: application/octet-stream, description: float32 LE x y z intensity per point}
      responses:
        '202':
          description: Queued.
          headers:
            Location: {schema: {type: string}, description: '/v1/frames/{id}'}
          content:
            application/json:
              schema:
                type: object
                required: [id, status, status_url]
                properties:
                  id: {type: string, examples: [h17]}
                  status: {const: queued}
                  status_url: {type: string}
        '400': {$ref: '#/components/responses/BadRequest'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '403': {$ref: '#/components/responses/Forbidden'}
        '411': {$ref: '#/components/responses/BadRequest'}
        '413': {$ref: '#/components/responses/BadRequest'}
        '415': {$ref: '#/components/responses/BadRequest'}
        '503': {$ref: '#/components/responses/Unavailable'}

  /v1/frames/{id}:
    get:
      tags: [ingest]
      summary: Status of a frame and the summary of its labels.
      operationId: frameStatus
      parameters:
        - name: id
          in: path
          required: true
          schema: {type: string, pattern: '^[A-Za-z0-9._:-]{1,64}$'}
      responses:
        '200':
          description: Status (the server remembers the last `ingest.status_history` frames).
          content:
            application/json:
              schema: {$ref: '#/components/schemas/FrameStatus'}
        '401': {$ref: '#/components/responses/Unauthorized'}
        '404': {$ref: '#/components/responses/NotFound'}

  /metrics:
    get:
      tags: [operations]
      summary: Prometheus metrics (text exposition format 0.0.4).
      description: |
        `semmap_frames_{in,labelled,fused,failed}_total`, `semmap_frames_dropped_total{reason}`,
        `semmap_queue_depth`, `semmap_queue_capacity`, `semmap_stage_duration_seconds{stage}`
        (histogram per pipeline stage, plus `label` and `fuse`),
        `semmap_http_requests_total{route,status}`, `semmap_http_request_duration_seconds{route,status}` (status class 2xx/4xx/5xx)
        (histogram), `semmap_http_rejected_total{reason}` (refused before routing),
        `semmap_calibration_drift_score`, `process_cpu_seconds_total`,
        `semmap_thread_cpu_seconds{thread}` (CPU time of the live threads by name).
      operationId: metrics
      responses:
        '200':
          description: Metrics.
          content:
            text/plain: {schema: {type: string}}
        '401': {$ref: '#/components/responses/Unauthorized'}

  /:
    get:
      tags: [operations]
      summary: The map viewer (HTML; also /web/viewer.js and /web/viewer.css).
      operationId: viewer
      security: [{}]
      responses:
        '200':
          description: The viewer page.
          content:
            text/html: {schema: {type: string}}
        '404': {$ref: '#/components/responses/NotFound'}

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer
      description: The write token (SEMMAP_WRITE_TOKEN) or, for reads when closed, the read token.

  parameters:
    Class:
      name: class
      in: query
      required: true
      description: A class of the taxonomy (`GET /v1/classes`); an unknown name lists the valid ones.
      schema: {type: string, examples: [pavement]}
    X: {name: x, in: query, description: 'ENU east [m]; with y', schema: {type: number}}
    Y: {name: y, in: query, description: 'ENU north [m]; with x', schema: {type: number}}
    Z: {name: z, in: query, description: 'ENU up [m]', schema: {type: number, default: 0}}
    Lat: {name: lat, in: query, description: 'WGS84 latitude [deg]; with lon, instead of x/y', schema: {type: number, minimum: -90, maximum: 90}}
    Lon: {name: lon, in: query, description: 'WGS84 longitude [deg]', schema: {type: number, minimum: -180, maximum: 180}}
    Alt: {name: alt, in: query, description: 'ellipsoidal height [m]; default: the origin height', schema: {type: number}}
    MinConfidence:
      name: min_confidence
      in: query
      description: Leave out voxels whose fused confidence of their class is below this.
      schema: {type: number, minimum: 0, maximum: 1, default: 0}
    Bbox:
      name: bbox
      in: query
      description: 'ENU box `xmin,ymin,xmax,ymax[,zmin,zmax]` [m]; edges at most 2000 m (configurable).'
      schema: {type: string, examples: ['-20,-20,20,20']}
    BboxWgs84:
      name: bbox_wgs84
      in: query
      description: 'WGS84 box `lon_min,lat_min,lon_max,lat_max` (GeoJSON order), instead of bbox.'
      schema: {type: string}

  responses:
    BadRequest:
      description: The request was wrong; `error.field` names the parameter or body field.
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
          example: {error: {code: invalid_argument, field: class, message: "unknown class 'pavment'; valid classes: tarmac, pavement, ..."}}
    Unauthorized:
      description: Missing or wrong bearer token (WWW-Authenticate names the scheme).
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Forbidden:
      description: Uploads are disabled (no write token configured).
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    NotFound:
      description: No such endpoint or id.
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    Unavailable:
      description: Back-pressure (queue full, export busy) or ingest disabled; see Retry-After.
      headers:
        Retry-After: {schema: {type: integer}}
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}
    ServerError:
      description: A fault of the server; the body is generic, the server log has the detail.
      content:
        application/json:
          schema: {$ref: '#/components/schemas/Error'}

  schemas:
    Vec3:
      type: array
      items: {type: number}
      minItems: 3
      maxItems: 3
    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message]
          properties:
            code:
              type: string
              description: invalid_argument, not_found, corrupt, unsupported, conflict, unauthorized, forbidden, queue_full, busy, body_too_large, length_required, transfer_encoding, content_encoding, reserved_header, head_timeout, overloaded, internal, ...
            message: {type: string}
            field: {type: string, description: 'the parameter, body field or header at fault'}
    ClassInfo:
      type: object
      required: [id, name, display_name, color, parent, leaf, ground]
      properties:
        id: {type: integer}
        name: {type: string, examples: [brick_wall]}
        display_name: {type: string, examples: [Brick wall]}
        color: {type: string, pattern: '^#[0-9a-f]{6}$'}
        parent: {type: [string, 'null']}
        leaf: {type: boolean}
        ground: {type: boolean}
    VoxelHit:
      type: object
      required: [class, enu, wgs84, distance_m, confidence, observations]
      properties:
        class: {type: string}
        enu: {$ref: '#/components/schemas/Vec3'}
        wgs84:
          description: '[lat_deg, lon_deg, alt_m]'
          $ref: '#/components/schemas/Vec3'
        distance_m: {type: number, description: 0 for box queries}
        confidence: {type: number, minimum: 0, maximum: 1}
        observations: {type: integer, minimum: 0}
    MapInfo:
      type: object
      required: [origin, resolution_m, tile_size_m, bounds, classes, counts, voxels, tiles, frames, runs]
      properties:
        origin:
          type: object
          properties:
            lat_deg: {type: number}
            lon_deg: {type: number}
            alt_m: {type: number}
        frame: {type: string}
        resolution_m: {type: number}
        tile_size_m: {type: number}
        bounds:
          type: [object, 'null']
          properties:
            min_enu: {$ref: '#/components/schemas/Vec3'}
            max_enu: {$ref: '#/components/schemas/Vec3'}
        bounds_wgs84:
          type: object
          properties:
            min: {$ref: '#/components/schemas/Vec3'}
            max: {$ref: '#/components/schemas/Vec3'}
        classes: {type: array, items: {type: string}}
        counts: {type: object, additionalProperties: {type: integer}}
        voxels: {type: integer}
        tiles: {type: integer}
        frames: {type: integer}
        runs:
          type: array
          items:
            type: object
            properties:
              id: {type: integer}
              source: {type: string}
              model: {type: string}
              started_utc: {type: string}
              frames: {type: integer}
        model_id: {type: string}
        schema_version: {type: integer}
    FrameUpload:
      type: object
      required: [stamp_ns, pose, scan]
      properties:
        stamp_ns: {type: integer, minimum: 0, description: 'acquisition time [ns]; a run keeps one frame per stamp'}
        id: {type: string, maxLength: 128, description: 'free text, printable ASCII (default http:<stamp>)'}
        pose:
          description: Pose of the lidar in the map — T_world_lidar (16 numbers, row-major, map ENU) or position_wgs84 + orientation_enu_xyzw.
          type: object
          properties:
            T_world_lidar: {type: array, items: {type: number}, minItems: 16, maxItems: 16}
            position_wgs84: {type: array, items: {type: number}, minItems: 3, maxItems: 3}
            orientation_enu_xyzw: {type: array, items: {type: number}, minItems: 4, maxItems: 4}
            covariance: {type: array, items: {type: number}, minItems: 36, maxItems: 36}
        scan:
          type: object
          required: [data]
          properties:
            encoding: {const: xyzi_f32le}
            points: {type: integer, description: optional check of the point count}
            data: {type: string, contentEncoding: base64, description: 'float32 LE x, y, z [m, lidar frame], intensity [0,1] per point'}
        image:
          type: object
          properties:
            encoding: {enum: [png, jpeg, bgr8]}
            width: {type: integer, description: bgr8 only}
            height: {type: integer, description: bgr8 only}
            data: {type: string, contentEncoding: base64}
        camera:
          description: Required with an image.
          type: object
          required: [K, width, height]
          properties:
            K: {type: array, items: {type: number}, minItems: 9, maxItems: 9, description: 'row-major 3x3 [px]'}
            distortion: {type: array, items: {type: number}, minItems: 5, maxItems: 5, description: k1 k2 p1 p2 k3}
            width: {type: integer}
            height: {type: integer}
        T_camera_lidar: {type: array, items: {type: number}, minItems: 16, maxItems: 16, description: required with an image}
    FrameStatus:
      type: object
      required: [id, origin, stamp_ns, status]
      properties:
        id: {type: string}
        origin: {type: string, description: http or the source path}
        stamp_ns: {type: integer}
        status: {enum: [queued, labelling, fused, duplicate, failed]}
        error: {type: string}
        labels:
          type: object
          properties:
            points_in: {type: integer}
            points_labelled: {type: integer}
            class_counts: {type: object, additionalProperties: {type: integer}}
            stage_ms: {type: object, additionalProperties: {type: number}}
